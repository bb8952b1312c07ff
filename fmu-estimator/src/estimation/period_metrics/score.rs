//! Period metrics of case C: scoring estimated periods against the truth's (Eq. 109).

use super::Period;

/// Errors of paired periods, estimate − truth.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PeriodScore {
    /// periods paired (within `max_dt` of each other)
    pub n_paired: usize,
    /// of those, periods with a phase in both (the phase RMSE is over these)
    pub n_phase: usize,
    /// RMSE and mean error of the amplitude \[deg\]
    pub amplitude_rmse_deg: f64,
    pub amplitude_bias_deg: f64,
    /// RMSE and mean error of the phase \[deg\]; each difference wrapped into [−90°, 90°)
    /// (phases live in [0°, 180°), so 179° vs 1° is an error of 2°)
    pub phase_rmse_deg: f64,
    pub phase_bias_deg: f64,
}

/// Pairs each estimated period with the truth period whose `t_peak` is nearest, if within
/// `max_dt` (both slices sorted by `t_peak`, as [`PeriodMetrics`](super::PeriodMetrics) reports them), and
/// returns the RMSEs of Eq. 109 (phase, over periods) and of the amplitude. Periods whose
/// `t_peak` is not finite are ignored. Offline scoring: allocates nothing, O(n + m).
pub fn score_periods(est: &[Period], truth: &[Period], max_dt: f64) -> PeriodScore {
    let mut s = PeriodScore::default();
    let (mut sa, mut sa2, mut sp, mut sp2) = (0.0, 0.0, 0.0, 0.0);
    let mut j = 0usize;
    for e in est.iter().filter(|p| p.t_peak.is_finite()) {
        while j + 1 < truth.len() && (truth[j + 1].t_peak - e.t_peak).abs() <= (truth[j].t_peak - e.t_peak).abs() {
            j += 1;
        }
        let Some(t) = truth.get(j) else { break };
        let within = (t.t_peak - e.t_peak).abs() <= max_dt;
        if !within {
            continue;
        }
        s.n_paired += 1;
        let da = e.amplitude_deg() - t.amplitude_deg();
        sa += da;
        sa2 += da * da;
        if e.phase_deg.is_finite() && t.phase_deg.is_finite() {
            let dp = (e.phase_deg - t.phase_deg + 90.0).rem_euclid(180.0) - 90.0;
            s.n_phase += 1;
            sp += dp;
            sp2 += dp * dp;
        }
    }
    let (n, m) = (s.n_paired as f64, s.n_phase as f64);
    s.amplitude_rmse_deg = if s.n_paired > 0 { (sa2 / n).sqrt() } else { f64::NAN };
    s.amplitude_bias_deg = if s.n_paired > 0 { sa / n } else { f64::NAN };
    s.phase_rmse_deg = if s.n_phase > 0 { (sp2 / m).sqrt() } else { f64::NAN };
    s.phase_bias_deg = if s.n_phase > 0 { sp / m } else { f64::NAN };
    s
}
