//! Parallel-plate sensor of case A: the off-axis rejection ratio (Eq. 56–57).

/// Off-axis rejection ratio (Eq. 56–57 as corrected by SPEC §4.5):
/// `R_off = 1 − (E_y / RMS(y_single)) / (θ̄_off/θ̄_main)`, `E_y = RMS(y_single − y_dual)`,
/// where `off_ratio` = θ̄_off/θ̄_main (e.g. 0.1 for 10 %). Returned as a fraction (0.9998 = 99.98 %).
/// Allocation-free. Panics if the slices differ in length; NaN for empty or all-zero y_single.
pub fn off_axis_rejection(y_single: &[f64], y_dual: &[f64], off_ratio: f64) -> f64 {
    assert_eq!(y_single.len(), y_dual.len(), "off_axis_rejection: y_single and y_dual differ in length");
    let mut se = 0.0;
    let mut ss = 0.0;
    for (&s, &d) in y_single.iter().zip(y_dual) {
        let e = s - d;
        se += e * e;
        ss += s * s;
    }
    if y_single.is_empty() || ss == 0.0 {
        return f64::NAN;
    }
    // E_y / RMS(y_single) = sqrt(Σe² / Σs²): the 1/N factors cancel.
    1.0 - (se / ss).sqrt() / off_ratio
}
