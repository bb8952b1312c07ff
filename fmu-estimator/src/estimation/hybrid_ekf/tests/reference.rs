//! The pseudo-linear filter's committed reference outputs, bit for bit (the general step; the
//! helpers are the parent module's).
use super::*;

/// Where the reference outputs of the pseudo-linear filter are committed (in `hybrid_ekf/`).
const REFERENCE: &str = "pseudo_linear_reference.csv";

/// The runs the reference holds: 20 000 samples of free decay from 0.15 rad at σ_n (seed 31),
/// through the streaming filter in three configurations (Euler + Table 4.1 fusion, hybrid;
/// exact discretisation + sub-sample fusion + peak-slope crossing angle, hybrid; the plain
/// EKF), each `(name, model, hybrid)`; rows every 250th sample and the last.
/// `jacobian`: None the model as [`ThresholdModel::new`] makes it (the API before the choice).
/// Every sample by the general step (`with_reference_step`: Table 4.1 as written, which the
/// reference holds bit for bit; the fast path is bounded against it in `hot.rs`).
fn reference_runs(jacobian: Option<Jacobian>) -> Vec<(&'static str, Vec<Out>)> {
    let rec = free_decay(20_000, 0.15, SIGMA_N, 31);
    let init = initial(&rec, 31);
    let configs = [
        (
            "euler_at_sample_threshold_hybrid",
            model(Discretisation::ForwardEuler, CrossingFusion::AtSample, SIGMA_N, 1e-6),
            true,
        ),
        (
            "exact_sub_sample_peak_slope_hybrid",
            model(Discretisation::ExactLinear, CrossingFusion::SubSample, SIGMA_N, 1e-6)
                .with_crossing(CrossingModel::PeakSlope),
            true,
        ),
        (
            "euler_at_sample_threshold_plain",
            model(Discretisation::ForwardEuler, CrossingFusion::AtSample, SIGMA_N, 1e-6),
            false,
        ),
    ];
    configs
        .into_iter()
        .map(|(name, m, hybrid)| {
            let m = match jacobian {
                Some(j) => m.with_jacobian(j),
                None => m,
            };
            let mut f = HybridEkf::new(m, dog(SIGMA_N), init, hybrid).expect("filter").with_reference_step(true);
            (name, run(&mut f, &rec))
        })
        .collect()
}

/// The reference rows of `runs`: `name,k,theta,omega,P00,P01,P11` of x̂⁻(t_{k+1}), each f64 as
/// the 16 hex digits of its bits.
fn reference_rows(runs: &[(&'static str, Vec<Out>)]) -> Vec<String> {
    let mut rows = Vec::new();
    for (name, out) in runs {
        let n = out.len();
        for k in (0..n).step_by(250).chain([n - 1]) {
            let e = &out[k].prior_next;
            let v = [e.x[0], e.x[1], e.P[(0, 0)], e.P[(0, 1)], e.P[(1, 1)]];
            let hex: Vec<String> = v.iter().map(|x| format!("{:016x}", x.to_bits())).collect();
            rows.push(format!("{name},{k},{}", hex.join(",")));
        }
    }
    rows
}

/// Writes the reference from the filter as it is (`cargo test --release -p fmu-estimator --
/// --ignored write_pseudo_linear_reference`): only after a change of the filter that is meant
/// to change its numbers.
#[test]
#[ignore]
fn write_pseudo_linear_reference() {
    let path = format!("{}/src/estimation/hybrid_ekf/{REFERENCE}", env!("CARGO_MANIFEST_DIR"));
    let mut text = String::from(
        "# x^-(t_k+1) of the pseudo-linear hybrid EKF (hybrid_ekf/tests.rs, reference_runs): f64 bits in hex\nname,k,theta,omega,P00,P01,P11\n",
    );
    for r in reference_rows(&reference_runs(None)) {
        text.push_str(&r);
        text.push('\n');
    }
    std::fs::write(&path, text).expect("write the reference");
}

/// `jacobian = 1` (the default) is bit for bit the filter from before the choice of Jacobian
/// existed, by the general step (the fast path is bounded against it in `tests/hot.rs`): the reference was written by the filter of commit 9741c5c (branch arch) and is
/// compared with tolerance 0 — the pseudo-linear row is the same arithmetic in the same order,
/// so nothing may round differently (the bits assume the same libm `exp` as this build's;
/// another platform's may round it differently and would need its own reference). The full
/// Jacobian on the same runs is far from it (the check has teeth).
#[test]
fn pseudo_linear_is_the_reference_bit_for_bit() {
    let want: Vec<&str> =
        include_str!("../pseudo_linear_reference.csv").lines().filter(|l| !l.starts_with('#')).skip(1).collect();
    for jacobian in [None, Some(Jacobian::PseudoLinear)] {
        let runs = reference_runs(jacobian);
        assert!(runs.iter().all(|(name, o)| name.ends_with("plain") || o.iter().filter(|o| o.fused).count() > 40));
        let got = reference_rows(&runs);
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert_eq!(g, w, "{jacobian:?}: the first row that differs from {REFERENCE}");
        }
    }
    let full = reference_rows(&reference_runs(Some(Jacobian::Full)));
    assert!(full.iter().zip(&want).filter(|(g, w)| g != w).count() > want.len() * 9 / 10);
}
