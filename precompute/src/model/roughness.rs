//! The running surface's roughness r(x) under the wheels: harmonic, a cosine dip, a measured profile, or random after a band spectrum.
//!
//! Positions are track positions, m, measured as the table's load positions
//! (wheel k stands at `a_k + V·t`). Roughness is positive downward, as every
//! displacement here: `r > 0` is a dip in the running surface, which lets the
//! wheel down and unloads it.
//!
//! Specs (`Roughness::parse`):
//! * `harmonic:wavelength=M,amplitude=M` — `r(x) = amplitude·sin(2π x / wavelength)`;
//! * `dip:depth=M,length=M,at=M` — a cosine dip (a welded joint, a squat):
//!   `r(x) = depth·(1 − cos(2π (x − at)/length))/2` for `at ≤ x ≤ at + length`, 0 elsewhere;
//! * `csv:FILE` — columns `position_m,roughness_m`, linear between rows; the
//!   rows must cover every wheel's path;
//! * `random:spectrum=iso3095|FILE,seed=N[,offset_db=DB]` — a random profile
//!   whose one-third-octave wavelength band levels follow a spectrum (below).
//!
//! **The random profile.** Band b (centre wavelength λ_b = 10^(−b/10) m,
//! edges λ_b·10^(±1/20)) of level L_b (dB re 1 µm) has RMS
//! `r_b = 1 µm·10^(L_b/20)`, carried by [`COMPONENTS_PER_BAND`] sinusoids of
//! equal amplitude `r_b·√(2/K)` at wavelengths spread evenly (in log) across
//! the band and phases drawn from a ChaCha8 generator seeded by `seed`: the
//! band level of the profile is L_b exactly (over lengths of many
//! wavelengths), and the profile is the same for the same seed on every
//! machine. `iso3095` is the rail roughness limit of ISO 3095:2013 (Figure
//! 2; the same curve as the TSI Noise limit listed in EN 15610:2009 Annex B)
//! over its defined bands, 40 cm to 0.315 cm, extended to 63 cm by its
//! long-wavelength slope (+2.1 dB per band: 19.2 dB at 50 cm, 21.3 dB at
//! 63 cm) and to 1 mm by its short-wavelength slope (−0.6 dB per band). A
//! `FILE` gives the bands itself: a CSV `wavelength_m,level_db` with
//! wavelengths at one-third-octave band centres. `offset_db` shifts every
//! band (e.g. +10 dB for a corrugated rail).

use super::track::ConfigError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};
use std::path::Path;

/// Sinusoids carrying each one-third-octave band of a random profile.
pub const COMPONENTS_PER_BAND: usize = 8;

/// ISO 3095:2013 Figure 2 limit, dB re 1 µm, for the bands 40 cm (b = 4) to 0.315 cm (b = 25).
const ISO3095_DB: [f64; 22] = [
    17.1, 15.0, 13.0, 11.0, 9.0, 7.0, 4.9, 2.9, 0.9, -1.1, -3.2, -5.0, -5.6, -6.2, -6.8, -7.4,
    -8.0, -8.6, -9.2, -9.8, -10.4, -11.0,
];
/// Band index of the first (longest) ISO 3095 band.
const ISO3095_FIRST_BAND: i32 = 4;
/// Band indices of the extended `iso3095` spectrum (63 cm .. 1 mm).
const ISO3095_EXTENDED: std::ops::RangeInclusive<i32> = 2..=30;

/// Largest roughness magnitude accepted, m (a deep wheel flat is ~2 mm).
pub const MAX_ROUGHNESS_M: f64 = 0.05;
/// Wavelengths and dip lengths accepted, m (0.1 mm up to 10 km).
pub const LENGTH_RANGE_M: (f64, f64) = (1e-4, 1e4);
/// Farthest track position a spec may name, m.
pub const MAX_POSITION_M: f64 = 1e6;

/// Centre wavelength of one-third-octave band `b`, m (`10^(−b/10)`).
pub fn band_centre_m(b: i32) -> f64 {
    10f64.powf(-f64::from(b) / 10.0)
}

/// The `iso3095` spectrum (module docs): `(band centre wavelength m, level dB re 1 µm)`, longest first.
///
/// ```
/// let s = railgreen_precompute::model::roughness::iso3095_spectrum();
/// let at = |cm: f64| s.iter().find(|(w, _)| (w * 100.0 / cm - 1.0).abs() < 0.03).unwrap().1;
/// assert_eq!((at(40.0), at(5.0), at(0.315)), (17.1, -1.1, -11.0));
/// ```
pub fn iso3095_spectrum() -> Vec<(f64, f64)> {
    let last = ISO3095_FIRST_BAND + ISO3095_DB.len() as i32 - 1;
    ISO3095_EXTENDED
        .map(|b| {
            let level = if b < ISO3095_FIRST_BAND {
                ISO3095_DB[0] + 2.1 * f64::from(ISO3095_FIRST_BAND - b)
            } else if b > last {
                ISO3095_DB[ISO3095_DB.len() - 1] - 0.6 * f64::from(b - last)
            } else {
                ISO3095_DB[(b - ISO3095_FIRST_BAND) as usize]
            };
            (band_centre_m(b), level)
        })
        .collect()
}

/// One sinusoid of a random profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Component {
    /// Wavelength, m.
    pub wavelength_m: f64,
    /// Amplitude, m.
    pub amplitude_m: f64,
    /// Phase, rad.
    pub phase_rad: f64,
}

/// A random profile: its band spectrum and the sinusoids realising it.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomProfile {
    /// `(band centre wavelength m, level dB re 1 µm)` of every band, longest first.
    pub bands: Vec<(f64, f64)>,
    /// The sinusoids, [`COMPONENTS_PER_BAND`] per band in the order of `bands`.
    pub components: Vec<Component>,
}

impl RandomProfile {
    /// The profile of `bands` (`(centre wavelength m, level dB re 1 µm)`) for `seed`.
    pub fn new(bands: Vec<(f64, f64)>, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let k = COMPONENTS_PER_BAND as f64;
        let mut components = Vec::with_capacity(bands.len() * COMPONENTS_PER_BAND);
        for &(centre, level) in &bands {
            let rms = 1e-6 * 10f64.powf(level / 20.0);
            let (long, ratio) = (centre * 10f64.powf(0.05), 10f64.powf(-0.1));
            for j in 0..COMPONENTS_PER_BAND {
                components.push(Component {
                    wavelength_m: long * ratio.powf((j as f64 + 0.5) / k),
                    amplitude_m: rms * (2.0 / k).sqrt(),
                    phase_rad: rng.random::<f64>() * TAU,
                });
            }
        }
        RandomProfile { bands, components }
    }

    /// Drops the bands whose centre is shorter than `min_wavelength_m` (e.g.
    /// not resolved by a time step at a speed); returns the dropped bands.
    pub fn keep_longer_than(&mut self, min_wavelength_m: f64) -> Vec<(f64, f64)> {
        let keep: Vec<bool> = self.bands.iter().map(|b| b.0 >= min_wavelength_m).collect();
        let mut flags = keep.iter().flat_map(|&k| [k; COMPONENTS_PER_BAND]);
        self.components.retain(|_| flags.next().unwrap_or(false));
        let (kept, dropped) = self
            .bands
            .iter()
            .zip(&keep)
            .partition::<Vec<_>, _>(|b| *b.1);
        let dropped = dropped.into_iter().map(|b| *b.0).collect();
        self.bands = kept.into_iter().map(|b| *b.0).collect();
        dropped
    }

    /// r(x), m.
    pub fn at_m(&self, x_m: f64) -> f64 {
        self.components
            .iter()
            .map(|c| c.amplitude_m * (TAU * x_m / c.wavelength_m + c.phase_rad).sin())
            .sum()
    }
}

/// A roughness profile r(x) (m, positive = dip) along the track.
#[derive(Debug, Clone, PartialEq)]
pub enum Roughness {
    /// `amplitude·sin(2π x / wavelength)`.
    Harmonic {
        /// Wavelength, m.
        wavelength_m: f64,
        /// Amplitude, m.
        amplitude_m: f64,
    },
    /// A cosine dip of `depth_m` over `length_m` starting at `at_m`.
    Dip {
        /// Depth, m (> 0: a dip).
        depth_m: f64,
        /// Length, m.
        length_m: f64,
        /// Start position, m.
        at_m: f64,
    },
    /// Measured `(position m, roughness m)` rows, increasing positions, linear between.
    Profile(Vec<(f64, f64)>),
    /// A random profile after a band spectrum.
    Random(RandomProfile),
}

fn spec_error(spec: &str, message: String) -> ConfigError {
    ConfigError {
        field: "roughness".into(),
        message: format!("`{spec}`: {message}"),
    }
}

/// `key=value` pairs of a spec body, each key at most once and among `keys`.
fn key_values<'a>(
    spec: &str,
    body: &'a str,
    keys: &[&str],
) -> Result<Vec<(&'a str, &'a str)>, ConfigError> {
    let mut out: Vec<(&str, &str)> = Vec::new();
    for kv in body.split(',').filter(|s| !s.trim().is_empty()) {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| spec_error(spec, format!("`{kv}` is not key=value")))?;
        let (k, v) = (k.trim(), v.trim());
        if !keys.contains(&k) {
            return Err(spec_error(
                spec,
                format!("unknown key `{k}` (expected {})", keys.join(", ")),
            ));
        }
        if out.iter().any(|(o, _)| *o == k) {
            return Err(spec_error(spec, format!("`{k}` given twice")));
        }
        out.push((k, v));
    }
    Ok(out)
}

/// The number given for `key`, checked against `ok` (described by `want`).
fn number(
    spec: &str,
    pairs: &[(&str, &str)],
    key: &str,
    ok: impl Fn(f64) -> bool,
    want: &str,
) -> Result<f64, ConfigError> {
    let text = pairs
        .iter()
        .find(|(k, _)| *k == key)
        .map(|(_, v)| *v)
        .ok_or_else(|| spec_error(spec, format!("needs {key}=...")))?;
    let v: f64 = text
        .parse()
        .map_err(|_| spec_error(spec, format!("{key} = `{text}` is not a number")))?;
    if v.is_finite() && ok(v) {
        Ok(v)
    } else {
        Err(spec_error(
            spec,
            format!("{key} must be {want}, got {}", crate::model::short(v)),
        ))
    }
}

/// Rows of a two-column CSV of finite numbers with the given header names.
fn read_pairs(path: &Path, columns: [&str; 2]) -> Result<Vec<(f64, f64)>, ConfigError> {
    let bad = |message: String| ConfigError {
        field: "roughness".into(),
        message: format!("{}: {message}", path.display()),
    };
    if path.as_os_str().is_empty() {
        return Err(ConfigError {
            field: "roughness".into(),
            message: "the spec names no file: give csv:FILE or spectrum=FILE".into(),
        });
    }
    let text = crate::model::input::read_text(path).map_err(|message| ConfigError {
        field: "roughness".into(),
        message,
    })?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let header: Vec<&str> = lines
        .next()
        .map(|(_, l)| l.split(',').map(str::trim).collect())
        .unwrap_or_default();
    let want = columns.join(",");
    crate::model::input::check_header(&header, columns[0], &|h| columns.contains(&h), &want)
        .map_err(bad)?;
    if header != columns {
        return Err(bad(format!(
            "the header must be `{}`, got `{}`",
            columns.join(","),
            header.join(",")
        )));
    }
    let mut rows = Vec::new();
    for (i, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let [a, b] = fields[..] else {
            return Err(bad(format!(
                "row {}: needs 2 columns, has {}",
                i + 1,
                fields.len()
            )));
        };
        let num = |t: &str| -> Result<f64, ConfigError> {
            t.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(format!("row {}: `{t}` is not a finite number", i + 1)))
        };
        rows.push((num(a)?, num(b)?));
    }
    Ok(rows)
}

impl Roughness {
    /// Parses a spec (module docs).
    ///
    /// ```
    /// use railgreen_precompute::model::roughness::Roughness;
    /// let dip = Roughness::parse("dip:depth=2e-4,length=0.3,at=1.0")?;
    /// assert_eq!(dip.at_m(1.15), 2e-4);
    /// assert!(Roughness::parse("dip:depth=2e-4,length=-1,at=0").is_err());
    /// # Ok::<(), railgreen_precompute::ConfigError>(())
    /// ```
    pub fn parse(spec: &str) -> Result<Self, ConfigError> {
        let (kind, body) = spec.split_once(':').ok_or_else(|| {
            spec_error(
                spec,
                "expected harmonic:..., dip:..., csv:FILE or random:...".into(),
            )
        })?;
        let magnitude = |v: f64| v.abs() <= MAX_ROUGHNESS_M;
        let max = format!("at most {MAX_ROUGHNESS_M} m in magnitude");
        let (lo, hi) = LENGTH_RANGE_M;
        let length_ok = |v: f64| (lo..=hi).contains(&v);
        let length = format!(
            "> 0 and within [{}, {}] m",
            crate::model::short(lo),
            crate::model::short(hi)
        );
        let at = format!("within ±{} m", crate::model::short(MAX_POSITION_M));
        match kind {
            "harmonic" => {
                let kv = key_values(spec, body, &["wavelength", "amplitude"])?;
                Ok(Roughness::Harmonic {
                    wavelength_m: number(spec, &kv, "wavelength", length_ok, &length)?,
                    amplitude_m: number(spec, &kv, "amplitude", magnitude, &max)?,
                })
            }
            "dip" => {
                let kv = key_values(spec, body, &["depth", "length", "at"])?;
                Ok(Roughness::Dip {
                    depth_m: number(spec, &kv, "depth", magnitude, &max)?,
                    length_m: number(spec, &kv, "length", length_ok, &length)?,
                    at_m: number(spec, &kv, "at", |v| v.abs() <= MAX_POSITION_M, &at)?,
                })
            }
            "csv" => {
                let rows = read_pairs(Path::new(body), ["position_m", "roughness_m"])?;
                let bad = |m: String| spec_error(spec, m);
                if rows.len() < 2 {
                    return Err(bad("needs at least two rows".into()));
                }
                if let Some(i) = rows.windows(2).position(|w| w[1].0 <= w[0].0) {
                    return Err(bad(format!("position_m must increase (row {})", i + 3)));
                }
                if let Some(i) = rows.iter().position(|r| !magnitude(r.1)) {
                    return Err(bad(format!("row {}: roughness_m is not {max}", i + 2)));
                }
                Ok(Roughness::Profile(rows))
            }
            "random" => {
                let kv = key_values(spec, body, &["spectrum", "seed", "offset_db"])?;
                let seed = number(
                    spec,
                    &kv,
                    "seed",
                    |v| v >= 0.0 && v.fract() == 0.0 && v < 2f64.powi(53),
                    "a whole number >= 0",
                )? as u64;
                let offset = match kv.iter().any(|(k, _)| *k == "offset_db") {
                    true => number(spec, &kv, "offset_db", |v| v.abs() <= 60.0, "within ±60 dB")?,
                    false => 0.0,
                };
                let name = kv
                    .iter()
                    .find(|(k, _)| *k == "spectrum")
                    .map(|(_, v)| *v)
                    .ok_or_else(|| spec_error(spec, "needs spectrum=iso3095|FILE".into()))?;
                let bands = if name == "iso3095" {
                    iso3095_spectrum()
                } else {
                    let rows = read_pairs(Path::new(name), ["wavelength_m", "level_db"])?;
                    for &(w, l) in &rows {
                        let b = -10.0 * w.log10();
                        if !(w > 0.0 && (b - b.round()).abs() < 0.05 && l.abs() <= 100.0) {
                            return Err(spec_error(
                                spec,
                                format!(
                                    "{name}: band ({} m, {} dB) is not at a one-third-octave \
                                     band centre 10^(-b/10) m with a level within ±100 dB",
                                    crate::model::short(w),
                                    crate::model::short(l)
                                ),
                            ));
                        }
                    }
                    if rows.is_empty() {
                        return Err(spec_error(spec, format!("{name}: no bands")));
                    }
                    rows
                };
                let bands = bands.into_iter().map(|(w, l)| (w, l + offset)).collect();
                Ok(Roughness::Random(RandomProfile::new(bands, seed)))
            }
            other => Err(spec_error(
                spec,
                format!("unknown kind `{other}` (harmonic, dip, csv, random)"),
            )),
        }
    }

    /// r(x), m (positive = dip). A measured profile is held constant beyond
    /// its ends; check [`Self::covers`] first.
    pub fn at_m(&self, x_m: f64) -> f64 {
        match self {
            Roughness::Harmonic {
                wavelength_m,
                amplitude_m,
            } => amplitude_m * (TAU * x_m / wavelength_m).sin(),
            Roughness::Dip {
                depth_m,
                length_m,
                at_m,
            } => {
                let s = (x_m - at_m) / length_m;
                if (0.0..=1.0).contains(&s) {
                    depth_m * 0.5 * (1.0 - (2.0 * PI * s).cos())
                } else {
                    0.0
                }
            }
            Roughness::Profile(rows) => {
                let i = rows
                    .partition_point(|r| r.0 <= x_m)
                    .clamp(1, rows.len() - 1);
                let (a, b) = (rows[i - 1], rows[i]);
                let s = ((x_m - a.0) / (b.0 - a.0)).clamp(0.0, 1.0);
                a.1 + s * (b.1 - a.1)
            }
            Roughness::Random(p) => p.at_m(x_m),
        }
    }

    /// Fails unless the profile is defined over `[from_m, to_m]` (only a measured one can fail).
    pub fn covers(&self, from_m: f64, to_m: f64) -> Result<(), ConfigError> {
        match self {
            Roughness::Profile(rows) => {
                let (a, b) = (rows[0].0, rows[rows.len() - 1].0);
                if a <= from_m && b >= to_m {
                    Ok(())
                } else {
                    Err(ConfigError {
                        field: "roughness".into(),
                        message: format!(
                            "the profile covers {} ..= {} m but the wheels travel over \
                             {} ..= {} m",
                            crate::model::short(a),
                            crate::model::short(b),
                            crate::model::short(from_m),
                            crate::model::short(to_m)
                        ),
                    })
                }
            }
            _ => Ok(()),
        }
    }
}

/// One-third-octave wavelength band levels of a profile `r_m` sampled every
/// `spacing_m` metres: `(band centre wavelength m, level dB re 1 µm)` for the
/// bands `b_first..=b_last` (centre `10^(−b/10)` m) that have at least one
/// frequency bin. One Hann-windowed segment, mean removed; the band's mean
/// square is the sum of its bins' power (Parseval, corrected for the window).
///
/// ```
/// use railgreen_precompute::model::roughness::third_octave_levels;
/// // 1 µm amplitude at 5 cm (band 13): 0.707 µm RMS, −3 dB
/// let r: Vec<f64> = (0..20_000).map(|i| 1e-6 * (i as f64 * 1e-3 / 0.05 * std::f64::consts::TAU).sin()).collect();
/// let bands = third_octave_levels(&r, 1e-3, 12, 14);
/// assert!((bands[1].1 + 3.01).abs() < 0.1, "{bands:?}");
/// ```
pub fn third_octave_levels(
    r_m: &[f64],
    spacing_m: f64,
    b_first: i32,
    b_last: i32,
) -> Vec<(f64, f64)> {
    let n = r_m.len();
    if n < 4 {
        return Vec::new();
    }
    let mean = r_m.iter().sum::<f64>() / n as f64;
    let window: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (TAU * i as f64 / n as f64).cos())
        .collect();
    let u = window.iter().map(|w| w * w).sum::<f64>() / n as f64;
    let mut input: Vec<f64> = r_m
        .iter()
        .zip(&window)
        .map(|(r, w)| (r - mean) * w)
        .collect();
    let mut planner = realfft::RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(n);
    let mut spectrum = fft.make_output_vec();
    if fft.process(&mut input, &mut spectrum).is_err() {
        return Vec::new();
    }
    let length_m = n as f64 * spacing_m;
    (b_first..=b_last)
        .filter_map(|b| {
            let centre = band_centre_m(b);
            let (long, short) = (centre * 10f64.powf(0.05), centre * 10f64.powf(-0.05));
            // bin j has wavelength length / j
            let (j0, j1) = (
                (length_m / long).ceil() as usize,
                (length_m / short).floor() as usize,
            );
            let j1 = j1.min(spectrum.len() - 1);
            (j0 >= 1 && j0 <= j1).then(|| {
                let power: f64 = spectrum[j0..=j1].iter().map(|c| c.norm_sqr()).sum();
                let mean_square = 2.0 * power / (n as f64 * n as f64 * u);
                (centre, 10.0 * (mean_square / 1e-12).log10())
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// RMS of `r` over `[0, len]` sampled every `dx`.
    fn rms(f: impl Fn(f64) -> f64, len: f64, dx: f64) -> f64 {
        let n = (len / dx) as usize;
        ((0..n).map(|i| f(i as f64 * dx).powi(2)).sum::<f64>() / n as f64).sqrt()
    }

    #[test]
    fn random_profile_has_the_band_levels_and_is_reproducible() {
        let p = RandomProfile::new(iso3095_spectrum(), 7);
        assert_eq!(p, RandomProfile::new(iso3095_spectrum(), 7));
        assert_ne!(p, RandomProfile::new(iso3095_spectrum(), 8));
        // One band alone: its RMS over 200 m is the band level's.
        for (b, &(centre, level)) in p.bands.iter().enumerate().step_by(5) {
            let comps = &p.components[b * COMPONENTS_PER_BAND..(b + 1) * COMPONENTS_PER_BAND];
            let band = |x: f64| -> f64 {
                comps
                    .iter()
                    .map(|c| c.amplitude_m * (TAU * x / c.wavelength_m + c.phase_rad).sin())
                    .sum()
            };
            let measured = 20.0 * (rms(band, 200.0, centre / 23.0) / 1e-6).log10();
            assert!(
                (measured - level).abs() < 0.2,
                "{centre} m: {measured} vs {level} dB"
            );
            for c in comps {
                let ratio = centre / c.wavelength_m;
                assert!(ratio > 10f64.powf(-0.05) && ratio < 10f64.powf(0.05));
            }
        }
        // Total RMS: the power sum of the bands, dominated by the longest.
        let power: f64 = p.bands.iter().map(|b| 10f64.powf(b.1 / 10.0)).sum();
        let total = rms(|x| p.at_m(x), 300.0, 5e-4);
        assert!(
            (total / (1e-6 * power.sqrt()) - 1.0).abs() < 0.1,
            "{total:e}"
        );
    }

    #[test]
    fn short_bands_are_dropped_with_their_components() {
        let mut p = RandomProfile::new(iso3095_spectrum(), 1);
        let all = p.bands.len();
        let dropped = p.keep_longer_than(0.01);
        assert_eq!(p.bands.len() + dropped.len(), all);
        assert!(p.bands.iter().all(|b| b.0 >= 0.01) && dropped.iter().all(|b| b.0 < 0.01));
        assert_eq!(p.components.len(), p.bands.len() * COMPONENTS_PER_BAND);
        assert!(p.components.iter().all(|c| c.wavelength_m > 0.0089));
    }

    #[test]
    fn specs_parse_and_bad_ones_name_the_problem() {
        let h = Roughness::parse("harmonic:wavelength=0.05,amplitude=1e-5").unwrap();
        assert!((h.at_m(0.0125) - 1e-5).abs() < 1e-18);
        let d = Roughness::parse("dip:depth=2e-4,length=0.3,at=2").unwrap();
        assert_eq!((d.at_m(1.99), d.at_m(2.15), d.at_m(2.31)), (0.0, 2e-4, 0.0));
        let cases = [
            (
                "harmonic:wavelength=0,amplitude=1e-5",
                "wavelength must be > 0",
            ),
            ("harmonic:wavelength=0.1", "needs amplitude"),
            ("harmonic:wavelength=0.1,amplitude=1", "at most 0.05 m"),
            ("dip:depth=1e-4,length=0.3,at=0,at=1", "given twice"),
            ("dip:depth=1e-4,len=0.3,at=0", "unknown key `len`"),
            ("random:spectrum=iso3095,seed=-1", "whole number"),
            ("random:spectrum=iso3095,seed=1.5", "whole number"),
            ("random:seed=1", "needs spectrum"),
            (
                "random:spectrum=/nonexistent.csv,seed=1",
                "/nonexistent.csv",
            ),
            ("csv:/nonexistent.csv", "/nonexistent.csv"),
            ("wavy:1", "unknown kind `wavy`"),
            ("nothing", "expected harmonic"),
        ];
        for (spec, want) in cases {
            let e = Roughness::parse(spec).unwrap_err().to_string();
            assert!(e.contains(want), "{spec}: {e}");
        }
    }

    #[test]
    fn measured_profiles_interpolate_and_must_cover_the_run() {
        let dir = tempfile_dir();
        let path = dir.join("r.csv");
        std::fs::write(&path, "position_m,roughness_m\n0,0\n1,1e-4\n2,0\n").unwrap();
        let r = Roughness::parse(&format!("csv:{}", path.display())).unwrap();
        assert!((r.at_m(0.5) - 5e-5).abs() < 1e-18);
        assert!(r.covers(0.0, 2.0).is_ok());
        assert!(
            r.covers(0.0, 2.5)
                .unwrap_err()
                .to_string()
                .contains("covers 0 ..= 2 m")
        );
        std::fs::write(&path, "position_m,roughness_m\n0,0\n0,1e-4\n").unwrap();
        let e = Roughness::parse(&format!("csv:{}", path.display())).unwrap_err();
        assert!(e.to_string().contains("must increase"), "{e}");
        std::fs::write(&path, "x,r\n0,0\n1,0\n").unwrap();
        let e = Roughness::parse(&format!("csv:{}", path.display())).unwrap_err();
        assert!(e.to_string().contains("header must be"), "{e}");
        std::fs::write(&path, "wavelength_m,level_db\n0.1,5\n0.0794,3\n").unwrap();
        let p = Roughness::parse(&format!(
            "random:spectrum={},seed=3,offset_db=-2",
            path.display()
        ))
        .unwrap();
        let Roughness::Random(p) = p else { panic!() };
        assert_eq!(p.bands, vec![(0.1, 3.0), (0.0794, 1.0)]);
        std::fs::write(&path, "wavelength_m,level_db\n0.09,5\n").unwrap();
        let e =
            Roughness::parse(&format!("random:spectrum={},seed=3", path.display())).unwrap_err();
        assert!(e.to_string().contains("band centre"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    fn tempfile_dir() -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("rg_roughness_{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}
