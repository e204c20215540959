//! Derived track quantities: static stiffness, receptance peaks, pinned-pinned and cut-off frequencies, decay rates.

use crate::Track;
use crate::model::beam::Beam;
use crate::receptance::{PeriodicTrack, ReceptanceSolver, SolveError};
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;

/// Static point stiffness of the track, N/m.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StaticStiffness {
    /// Load and response at mid-span.
    pub mid_span: f64,
    /// Load and response above a sleeper.
    pub sleeper: f64,
}

/// A peak of the point receptance.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Resonance {
    /// Frequency of the peak, Hz.
    pub frequency_hz: f64,
    /// Where load and response are: `"mid_span"` or `"sleeper"`.
    pub position: &'static str,
    /// `|G(x, x)|` at the peak, m/N.
    pub receptance_m_per_n: f64,
}

/// What `railgreen track-info` prints.
#[derive(Debug, Clone, Serialize)]
pub struct TrackInfo {
    /// Static point stiffness at mid-span and above a sleeper, N/m.
    pub static_stiffness_n_per_m: StaticStiffness,
    /// Pinned-pinned resonance of the track: peak of the mid-span point receptance near the span's closed form, Hz.
    pub pinned_pinned_hz: f64,
    /// First bending frequency of a simply supported span `d` of the rail (closed form), Hz.
    pub pinned_pinned_span_hz: f64,
    /// Peaks of the point receptances between 1 Hz and 1.5 × the pinned-pinned frequency, Hz.
    pub resonances_hz: Vec<f64>,
    /// The same peaks with where they are and how high.
    pub resonances: Vec<Resonance>,
    /// Shear cut-off frequency of the rail, Hz.
    pub cut_off_hz: f64,
    /// Sleeper spacing `d`, m.
    pub sleeper_bay_m: f64,
    /// Critical speed (beam on the equivalent uniform foundation), m/s: see [`critical_speed_m_per_s`].
    pub critical_speed_m_per_s: f64,
    /// Shear-wave speed of the rail, m/s: see [`shear_wave_speed_m_per_s`].
    pub shear_wave_speed_m_per_s: f64,
}

/// Sweep, locate and refine peaks of `|f|` on `[f_lo, f_hi]` (Hz) at step `df`.
fn peaks(
    f: &(dyn Fn(f64) -> Result<f64, SolveError> + Sync),
    f_lo: f64,
    f_hi: f64,
    df: f64,
) -> Result<Vec<(f64, f64)>, SolveError> {
    let grid = crate::receptance::frequency_grid(f_lo, f_hi, df);
    let vals: Vec<f64> = grid.par_iter().map(|&x| f(x)).collect::<Result<_, _>>()?;
    let mut out = Vec::new();
    for k in 1..grid.len().saturating_sub(1) {
        if vals[k] > vals[k - 1] && vals[k] >= vals[k + 1] {
            // Golden-section refinement inside the bracketing cells.
            let (mut a, mut b) = (grid[k - 1], grid[k + 1]);
            let g = 0.5 * (5f64.sqrt() - 1.0);
            for _ in 0..40 {
                let c = b - g * (b - a);
                let d = a + g * (b - a);
                if f(c)? > f(d)? {
                    b = d;
                } else {
                    a = c;
                }
            }
            let x = 0.5 * (a + b);
            out.push((x, f(x)?));
        }
    }
    Ok(out)
}

/// Phase speed of shear waves in the rail, `sqrt(kappa mu / rho)`, m/s.
pub fn shear_wave_speed_m_per_s(track: &Track) -> f64 {
    let r = &track.rail;
    (r.kappa * r.mu / r.rho).sqrt()
}

/// Critical speed of the track, m/s: the lowest bending-wave phase speed
/// `2 beta sqrt(EI / m)` of an Euler beam on the uniform elastic foundation
/// with the same static mid-span point stiffness `K = 8 EI beta^3`
/// (the textbook estimate; a load near it excites a growing, ringing response).
pub fn critical_speed_m_per_s(track: &Track) -> Result<f64, SolveError> {
    let p = PeriodicTrack::new(track);
    let k = 1.0 / p.point(0.0, track.support.d / 2.0)?.re;
    let ei = track.rail.e * track.rail.i;
    let beta = (k / (8.0 * ei)).cbrt();
    Ok(2.0 * beta * (ei / track.rail.m).sqrt())
}

impl TrackInfo {
    /// Compute the derived quantities of `track` with the exact periodic solver.
    pub fn compute(track: &Track) -> Result<Self, SolveError> {
        let p = PeriodicTrack::new(track);
        let d = track.support.d;
        let beam = Beam::new(&track.rail);
        let k_mid = 1.0 / p.point(0.0, d / 2.0)?.re;
        let k_sl = 1.0 / p.point(0.0, 0.0)?.re;
        let span_hz = beam.pinned_pinned_span_hz(d);
        let p = &p;
        let point = |x: f64| move |f: f64| Ok(p.point(2.0 * PI * f, x)?.norm());
        let mid = point(d / 2.0);
        let pp = peaks(&mid, 0.75 * span_hz, 1.25 * span_hz, 0.5)?;
        let pinned_pinned_hz = pp
            .iter()
            .copied()
            .fold(None, |best: Option<(f64, f64)>, c| match best {
                Some(b) if b.1 >= c.1 => Some(b),
                _ => Some(c),
            })
            .map_or(span_hz, |b| b.0);
        let f_hi = 1.5 * pinned_pinned_hz;
        let mut resonances = Vec::new();
        for (name, x) in [("mid_span", d / 2.0), ("sleeper", 0.0)] {
            for (f, g) in peaks(&point(x), 1.0, f_hi, 1.0)? {
                resonances.push(Resonance {
                    frequency_hz: f,
                    position: name,
                    receptance_m_per_n: g,
                });
            }
        }
        resonances.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
        let info = TrackInfo {
            static_stiffness_n_per_m: StaticStiffness {
                mid_span: k_mid,
                sleeper: k_sl,
            },
            pinned_pinned_hz,
            critical_speed_m_per_s: critical_speed_m_per_s(track)?,
            shear_wave_speed_m_per_s: shear_wave_speed_m_per_s(track),
            pinned_pinned_span_hz: span_hz,
            resonances_hz: resonances.iter().map(|r| r.frequency_hz).collect(),
            resonances,
            cut_off_hz: beam.cut_off_hz(),
            sleeper_bay_m: d,
        };
        info.check()?;
        Ok(info)
    }

    /// Fails unless every derived quantity is physical (finite, and > 0
    /// where it must be): a track whose values are each within range but
    /// whose combination the solver cannot resolve is an error naming the
    /// inputs it comes from, never output.
    fn check(&self) -> Result<(), SolveError> {
        let s = &self.static_stiffness_n_per_m;
        let positive = [
            (
                "static stiffness at mid-span, N/m",
                s.mid_span,
                "support.pad.kr, support.ballast.kb, support.subgrade.ks",
            ),
            (
                "static stiffness above a sleeper, N/m",
                s.sleeper,
                "support.pad.kr, support.ballast.kb, support.subgrade.ks",
            ),
            (
                "pinned-pinned frequency, Hz",
                self.pinned_pinned_hz,
                "rail.E, rail.I, rail.m, support.d",
            ),
            (
                "pinned-pinned span frequency, Hz",
                self.pinned_pinned_span_hz,
                "rail.E, rail.I, rail.m, support.d",
            ),
            (
                "cut-off frequency, Hz",
                self.cut_off_hz,
                "rail.kappa, rail.mu, rail.S, rail.rho, rail.I",
            ),
            (
                "critical speed, m/s",
                self.critical_speed_m_per_s,
                "rail.E, rail.I, rail.m and the support stiffnesses",
            ),
            (
                "shear-wave speed, m/s",
                self.shear_wave_speed_m_per_s,
                "rail.kappa, rail.mu, rail.rho",
            ),
        ];
        for (what, v, inputs) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(SolveError::general(&format!(
                    "the track's {what} comes out as {}, not a finite value > 0: the inputs it \
                     depends on ({inputs}) are outside what the solver resolves together",
                    crate::model::short(v)
                )));
            }
        }
        for r in &self.resonances {
            if !(r.frequency_hz.is_finite() && r.receptance_m_per_n.is_finite()) {
                return Err(SolveError::general(&format!(
                    "a resonance of the track comes out as {} Hz, {} m/N: the rail and support \
                     values are outside what the solver resolves together",
                    crate::model::short(r.frequency_hz),
                    crate::model::short(r.receptance_m_per_n)
                )));
            }
        }
        Ok(())
    }
}

/// Decay rate of the rail's vibration in one one-third-octave band.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BandDecay {
    /// Nominal band centre frequency, Hz.
    pub centre_hz: f64,
    /// Track decay rate, dB/m.
    pub decay_rate_db_per_m: f64,
}

/// Nominal one-third-octave centre frequencies of EN 15461 (100 Hz to 5 kHz).
pub const THIRD_OCTAVE_CENTRES_HZ: [f64; 18] = [
    100.0, 125.0, 160.0, 200.0, 250.0, 315.0, 400.0, 500.0, 630.0, 800.0, 1000.0, 1250.0, 1600.0,
    2000.0, 2500.0, 3150.0, 4000.0, 5000.0,
];

/// Distances from the excitation (in sleeper bays; excitation and responses at mid-span).
///
/// Denser near the source as in EN 15461, out to 72 bays, so that even the
/// slowly decaying pinned-pinned band (≈1 dB/m) has decayed by > 40 dB.
pub const DECAY_POSITIONS_BAYS: [f64; 22] = [
    0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 10.0, 12.0, 16.0, 20.0, 24.0, 30.0,
    36.0, 48.0, 60.0, 72.0,
];

/// Track decay rate per band (EN 15461 definition) from the modelled transfer receptances.
///
/// `DR = 10 log10(e) / sum_n (|G(x_n)|^2 / |G(x_0)|^2) dx_n`, with the band
/// power `|G|^2` averaged over `lines_per_band` log-spaced frequencies and
/// `dx_n` the trapezoid width of position `n`.
pub fn decay_rates(track: &Track, lines_per_band: usize) -> Result<Vec<BandDecay>, SolveError> {
    let p = PeriodicTrack::new(track);
    let d = track.support.d;
    let xs: Vec<f64> = DECAY_POSITIONS_BAYS
        .iter()
        .map(|b| d / 2.0 + b * d)
        .collect();
    let widths: Vec<f64> = (0..xs.len())
        .map(|n| {
            let lo = if n == 0 {
                xs[0]
            } else {
                0.5 * (xs[n - 1] + xs[n])
            };
            let hi = if n + 1 == xs.len() {
                xs[n]
            } else {
                0.5 * (xs[n] + xs[n + 1])
            };
            hi - lo
        })
        .collect();
    THIRD_OCTAVE_CENTRES_HZ
        .par_iter()
        .map(|&fc| {
            let (lo, hi) = (fc * 2f64.powf(-1.0 / 6.0), fc * 2f64.powf(1.0 / 6.0));
            let mut power = vec![0.0; xs.len()];
            for j in 0..lines_per_band.max(1) {
                let f = lo * (hi / lo).powf((j as f64 + 0.5) / lines_per_band.max(1) as f64);
                let g = p.responses(2.0 * PI * f, d / 2.0, &xs)?;
                for (pw, gx) in power.iter_mut().zip(&g) {
                    *pw += gx[0].norm_sqr();
                }
            }
            let sum: f64 = power
                .iter()
                .zip(&widths)
                .map(|(pw, dx)| pw / power[0] * dx)
                .sum();
            Ok(BandDecay {
                centre_hz: fc,
                decay_rate_db_per_m: 10.0 * std::f64::consts::E.log10() / sum,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_track_info() {
        let info = TrackInfo::compute(&Track::paper()).unwrap();
        eprintln!("{}", serde_json::to_string_pretty(&info).unwrap());
        let s = info.static_stiffness_n_per_m;
        assert!(s.sleeper > s.mid_span && s.mid_span > 5e7 && s.sleeper < 2e8);
        assert!((1000.0..1150.0).contains(&info.pinned_pinned_hz));
        assert!(info.resonances_hz.iter().any(|&f| f < 200.0));
    }

    /// Static point stiffness above a sleeper and at mid-span of a Timoshenko
    /// beam on discrete 2x2 springs `k_s` (on `[w, theta]`) every `d`, by the
    /// direct stiffness method: the static Timoshenko element matrix is exact
    /// for nodal loads, so with nodes at the sleepers and mid-spans the only
    /// approximation is the finite length (60 bays; the bowl decays within a
    /// few bays).
    fn beam_on_discrete_springs(t: &Track, k_s: nalgebra::Matrix2<f64>) -> (f64, f64) {
        let r = &t.rail;
        let (ei, gak) = (r.e * r.i, r.kappa * r.mu * r.s);
        let len = t.support.d / 2.0;
        let phi = 12.0 * ei / (gak * len * len);
        let c = ei / ((1.0 + phi) * len.powi(3));
        let l = len;
        let ke = nalgebra::Matrix4::new(
            12.0,
            6.0 * l,
            -12.0,
            6.0 * l,
            6.0 * l,
            (4.0 + phi) * l * l,
            -6.0 * l,
            (2.0 - phi) * l * l,
            -12.0,
            -6.0 * l,
            12.0,
            -6.0 * l,
            6.0 * l,
            (2.0 - phi) * l * l,
            -6.0 * l,
            (4.0 + phi) * l * l,
        ) * c;
        let bays = 60;
        let nodes = 2 * bays + 1;
        let mut k = nalgebra::DMatrix::<f64>::zeros(2 * nodes, 2 * nodes);
        for e in 0..nodes - 1 {
            for i in 0..4 {
                for j in 0..4 {
                    k[(2 * e + i, 2 * e + j)] += ke[(i, j)];
                }
            }
        }
        for n in (0..nodes).step_by(2) {
            for i in 0..2 {
                for j in 0..2 {
                    k[(2 * n + i, 2 * n + j)] += k_s[(i, j)];
                }
            }
        }
        let lu = k.lu();
        let stiffness = |node: usize| {
            let mut f = nalgebra::DVector::<f64>::zeros(2 * nodes);
            f[2 * node] = 1.0;
            1.0 / lu.solve(&f).unwrap()[2 * node]
        };
        (stiffness(bays), stiffness(bays + 1))
    }

    #[test]
    fn static_stiffness_of_every_layout_is_a_beam_on_discrete_springs() {
        let mut sleeper_on_ground = Track::paper();
        sleeper_on_ground.name = "sleeper on rigid ground".into();
        sleeper_on_ground.support.ballast = None;
        sleeper_on_ground.support.subgrade = None;
        for t in [
            Track::paper(),
            Track::pad_sleeper_ballast(),
            sleeper_on_ground,
            Track::one_layer(),
        ] {
            let k_s = crate::model::support::SupportModel::new(&t.support, t.rail.h)
                .stiffness(0.0)
                .unwrap()
                .map(|z| z.re);
            let (sleeper, mid_span) = beam_on_discrete_springs(&t, k_s);
            let s = TrackInfo::compute(&t).unwrap().static_stiffness_n_per_m;
            let e = ((s.sleeper - sleeper) / sleeper)
                .abs()
                .max(((s.mid_span - mid_span) / mid_span).abs());
            eprintln!(
                "{}: sleeper {sleeper:e} N/m, mid-span {mid_span:e} N/m; solver {e:.1e} off",
                t.name
            );
            assert!(
                e < 1e-9,
                "{}: {s:?} vs sleeper {sleeper:e}, mid-span {mid_span:e}",
                t.name
            );
        }
    }

    #[test]
    fn pinned_pinned_band_decays_slowest() {
        let t = Track::paper();
        let dr = decay_rates(&t, 8).unwrap();
        for b in &dr {
            assert!(b.decay_rate_db_per_m > 0.0 && b.decay_rate_db_per_m.is_finite());
        }
        // The pinned-pinned band decays slowest.
        let min = dr
            .iter()
            .min_by(|a, b| a.decay_rate_db_per_m.total_cmp(&b.decay_rate_db_per_m))
            .unwrap();
        eprintln!("{dr:?}");
        assert!((800.0..=1250.0).contains(&min.centre_hz), "{min:?}");
    }
}
