//! The track (Timoshenko rail, discrete 5-DOF supports, derived data), the wheels on it and the roughness between them.

pub mod beam;
#[cfg(test)]
mod hostile_tests;
pub mod input;
pub mod roughness;
pub mod support;
pub mod track;
pub mod track_info;
pub mod wheel;

/// `x` in short form for messages: plain up to six significant digits
/// between 1e-3 and 1e6 (`20`, `0.25`, `1067`), else scientific with up to
/// three (`1e-300`, `3.4e38`); `NaN`, `inf`, `-inf` as such.
///
/// ```
/// use railgreen_precompute::model::short;
/// assert_eq!(short(1e-300), "1e-300");
/// assert_eq!(short(5e-324), "5e-324");
/// assert_eq!(short(f64::from(f32::MAX)), "3.4e38");
/// assert_eq!(short(20.0), "20");
/// assert_eq!(short(-0.1), "-0.1");
/// assert_eq!(short(1067.0), "1067");
/// assert_eq!(short(f64::NAN), "NaN");
/// ```
pub fn short(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if (1e-3..1e6).contains(&a) {
        let rounded: f64 = format!("{x:.5e}").parse().unwrap_or(x);
        return format!("{rounded}");
    }
    let shortest = format!("{x:e}");
    if shortest
        .split('e')
        .next()
        .is_some_and(|m| m.trim_start_matches('-').len() <= 4)
    {
        return shortest;
    }
    let s = format!("{x:.2e}");
    match s.split_once('e') {
        Some((mantissa, exponent)) => {
            let mantissa = if mantissa.contains('.') {
                mantissa.trim_end_matches('0').trim_end_matches('.')
            } else {
                mantissa
            };
            format!("{mantissa}e{exponent}")
        }
        None => s,
    }
}
