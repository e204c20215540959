//! The values of the options: the fixed sets of words (`clap::ValueEnum`) and
//! the parsers of numbers, lists and spec strings (`value_parser`), so that a
//! bad value is refused while the command line is read, naming its flag.

use railgreen_core::{Harmonic, SpeedBlend};
use railgreen_precompute::model::roughness::Roughness;
use railgreen_precompute::model::{input, short};
use railgreen_precompute::run::speed::SpeedProfile;
use railgreen_precompute::table::scenario::{Storage, TailKind};
use std::path::{Path, PathBuf};

/// How a table set's kernel takes its output from the two tables around the current speed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Blend {
    /// Linear in speed between the two tables (the heads from a cache
    /// re-blended within --head-refresh-ms, the tails' modes up to
    /// --tail-split-hz blended, those above from one table)
    #[default]
    Interpolated,
    /// The table nearest the current speed (a constant-speed step plus a second tail update)
    Nearest,
}

impl Blend {
    /// The kernel's blend.
    pub fn core(self) -> SpeedBlend {
        match self {
            Blend::Interpolated => SpeedBlend::Interpolated,
            Blend::Nearest => SpeedBlend::Nearest,
        }
    }

    /// The `--blend` word.
    pub fn name(self) -> &'static str {
        match self {
            Blend::Interpolated => "interpolated",
            Blend::Nearest => "nearest",
        }
    }
}

/// How a table stores its weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum StorageArg {
    /// IEEE-754 binary32 weights
    F32,
    /// 16-bit integers with one f32 scale per row (half the size)
    I16,
}

impl From<StorageArg> for Storage {
    fn from(s: StorageArg) -> Self {
        match s {
            StorageArg::F32 => Storage::F32,
            StorageArg::I16 => Storage::I16,
        }
    }
}

/// How a table stores the memory beyond its full-rate head.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TailArg {
    /// A recursive tail of damped modes fitted to the rows
    Modal,
    /// The whole memory at full rate
    None,
}

impl From<TailArg> for TailKind {
    fn from(t: TailArg) -> Self {
        match t {
            TailArg::Modal => TailKind::Modal,
            TailArg::None => TailKind::None,
        }
    }
}

/// How `receptance` solves the track.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// The exact Floquet solution of the infinite periodic track
    Periodic,
    /// A free rail on --bays discrete supports
    Direct,
}

/// The full solvers `compare` runs the table kernel against.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Against {
    /// The direct convolution (f64 Green's matrices at every step's exact phase)
    Direct,
    /// The finite-element model
    Fe,
    /// Both (the direct convolution is the reference)
    All,
}

/// A comma-separated list of finite numbers (`-1.8,0`).
#[derive(Clone, Debug, PartialEq)]
pub struct List(pub Vec<f64>);

/// A finite number.
fn finite(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let v: f64 = t.parse().map_err(|_| format!("`{t}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{t}` is not finite: give a finite number"))
    }
}

/// A finite number (a flag's value; its range is checked where it is used).
pub fn parse_finite(text: &str) -> Result<f64, String> {
    finite(text)
}

/// Longest simulated time accepted, s (a longer run is refused as it is
/// read; a long one by the run's cost estimate).
pub const MAX_DURATION_S: f64 = 1e7;

/// A simulated time: finite, > 0 and at most [`MAX_DURATION_S`].
pub fn parse_duration(text: &str) -> Result<f64, String> {
    let v = finite(text)?;
    if v > 0.0 && v <= MAX_DURATION_S {
        Ok(v)
    } else {
        Err(format!(
            "{} is not a duration: give one in (0, {}] s",
            short(v),
            short(MAX_DURATION_S)
        ))
    }
}

/// A speed of 0 m/s or more (`--standstill-below`), within f32.
pub fn parse_standstill(text: &str) -> Result<f32, String> {
    let v = finite(text)?;
    if (0.0..=f64::from(f32::MAX)).contains(&v) {
        Ok(v as f32)
    } else {
        Err(format!(
            "{} is not a speed: give one of 0 m/s or more",
            short(v)
        ))
    }
}

/// Parses a [`List`].
pub fn parse_list(text: &str) -> Result<List, String> {
    text.split(',')
        .map(finite)
        .collect::<Result<_, _>>()
        .map(List)
}

/// The speeds of a table set: `MIN:MAX:STEP` or a list, strictly increasing (m/s).
#[derive(Clone, Debug, PartialEq)]
pub struct Speeds(pub Vec<f64>);

/// Parses [`Speeds`].
pub fn parse_speeds(text: &str) -> Result<Speeds, String> {
    railgreen_precompute::table::set::parse_speeds(text).map(Speeds)
}

/// Where `receptance`'s unit force stands in its bay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Source {
    /// Half-way between two sleepers.
    MidSpan,
    /// Above a sleeper.
    Sleeper,
    /// This far from a sleeper, m.
    Metres(f64),
}

impl Source {
    /// Metres from a sleeper in a bay of `bay_m`.
    pub fn metres(self, bay_m: f64) -> f64 {
        match self {
            Source::MidSpan => bay_m / 2.0,
            Source::Sleeper => 0.0,
            Source::Metres(x) => x,
        }
    }
}

/// Parses a [`Source`]: `mid-span`, `sleeper` or metres.
pub fn parse_source(text: &str) -> Result<Source, String> {
    match text.trim() {
        "mid-span" => Ok(Source::MidSpan),
        "sleeper" => Ok(Source::Sleeper),
        t => finite(t)
            .map(Source::Metres)
            .map_err(|e| format!("{e}: give mid-span, sleeper or a position in metres")),
    }
}

/// One `--load` history.
#[derive(Clone, Debug, PartialEq)]
pub enum LoadArg {
    /// `harmonic:freq=HZ[,amp=N][,phase=RAD]`.
    Harmonic(Harmonic),
    /// `constant:N`.
    Constant(f64),
    /// `csv:FILE` (read when the run's duration is known).
    Csv(PathBuf),
}

/// Highest frequency of a harmonic load, Hz.
pub const MAX_LOAD_FREQUENCY_HZ: f64 = 1e6;

/// Parses a [`LoadArg`].
pub fn parse_load(spec: &str) -> Result<LoadArg, String> {
    let (kind, rest) = spec
        .split_once(':')
        .ok_or_else(|| "expected harmonic:freq=HZ,.., constant:N or csv:FILE".to_string())?;
    let number =
        |name: &str, text: &str| finite(text).map_err(|e| format!("`{name}={}`: {e}", text.trim()));
    match kind {
        "constant" => Ok(LoadArg::Constant(number("constant", rest)?)),
        "csv" if !rest.trim().is_empty() => Ok(LoadArg::Csv(PathBuf::from(rest))),
        "csv" => Err("csv: needs a file name (csv:FILE)".into()),
        "harmonic" => {
            let (mut freq, mut amp, mut phase) = (None, 1.0, 0.0);
            for kv in rest.split(',') {
                let (k, v) = kv
                    .split_once('=')
                    .ok_or_else(|| format!("`{kv}` is not key=value"))?;
                match k.trim() {
                    "freq" => freq = Some(number("freq", v)?),
                    "amp" => amp = number("amp", v)?,
                    "phase" => phase = number("phase", v)?,
                    other => {
                        return Err(format!("unknown harmonic key `{other}` (freq, amp, phase)"));
                    }
                }
            }
            let freq = freq.ok_or_else(|| "harmonic needs freq=HZ".to_string())?;
            if !(0.0..=MAX_LOAD_FREQUENCY_HZ).contains(&freq) {
                return Err(format!(
                    "freq={}: must be >= 0 and at most {} Hz",
                    short(freq),
                    short(MAX_LOAD_FREQUENCY_HZ)
                ));
            }
            Ok(LoadArg::Harmonic(Harmonic {
                amplitude_n: amp,
                frequency_hz: freq,
                phase_rad: phase,
            }))
        }
        _ => Err(format!("unknown kind `{kind}` (harmonic, constant or csv)")),
    }
}

/// A `--speed-profile`: its spec and the speed history it gives.
#[derive(Clone, Debug, PartialEq)]
pub struct ProfileArg {
    /// The file of a `csv:FILE` spec (read by [`ProfileArg::profile`], when
    /// the run's limits are known).
    pub file: Option<PathBuf>,
    /// The history of a `ramp:` or `constant:` spec, validated.
    pub given: Option<SpeedProfile>,
}

impl ProfileArg {
    /// The speed history: the spec's, or the CSV's, read now (its size
    /// checked against `--max-memory` first), validated.
    pub fn profile(&self) -> Result<SpeedProfile, String> {
        match (&self.given, &self.file) {
            (Some(p), _) => Ok(p.clone()),
            (None, Some(file)) => read_profile(file),
            (None, None) => Err("no speed profile".into()),
        }
    }
}

/// Parses a [`ProfileArg`]: `ramp:from=V0,to=V1,accel=A` (no `accel` when
/// V0 = V1), `constant:V` or `csv:FILE` (`time_s,speed_m_per_s`, read later).
pub fn parse_profile(spec: &str) -> Result<ProfileArg, String> {
    const KINDS: &str = "give `ramp:from=V0,to=V1,accel=A`, `constant:V` or `csv:FILE`";
    let profile = if let Some(args) = spec.strip_prefix("ramp:") {
        let (mut from, mut to, mut accel) = (None, None, None);
        for kv in args.split(',') {
            let (k, v) = kv
                .split_once('=')
                .ok_or_else(|| format!("ramp: `{kv}` is not KEY=VALUE (from, to, accel)"))?;
            let k = k.trim();
            let v = finite(v).map_err(|e| format!("ramp {k}=: {e}"))?;
            match k {
                "from" => from = Some(v),
                "to" => to = Some(v),
                "accel" => accel = Some(v),
                other => return Err(format!("ramp: unknown key `{other}` (from, to, accel)")),
            }
        }
        match (from, to, accel) {
            (Some(from), Some(to), Some(accel)) => SpeedProfile::Ramp { from, to, accel },
            (Some(from), Some(to), None) if from == to => SpeedProfile::Constant(from),
            _ => {
                return Err(
                    "a ramp needs from=, to= and accel= (accel may be left out when from = to; \
                     constant:V for one speed)"
                        .into(),
                );
            }
        }
    } else if let Some(v) = spec.strip_prefix("constant:") {
        SpeedProfile::Constant(finite(v).map_err(|e| format!("constant:V: {e}"))?)
    } else if let Some(file) = spec.strip_prefix("csv:") {
        if file.trim().is_empty() {
            return Err("csv: needs a file name (csv:FILE)".into());
        }
        return Ok(ProfileArg {
            file: Some(PathBuf::from(file)),
            given: None,
        });
    } else {
        return Err(KINDS.into());
    };
    profile.validate()?;
    Ok(ProfileArg {
        file: None,
        given: Some(profile),
    })
}

/// A speed profile CSV `time_s,speed_m_per_s` (its size checked first).
fn read_profile(path: &Path) -> Result<SpeedProfile, String> {
    let text = input::read_text(path)?;
    SpeedProfile::from_csv(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// A `--roughness`: its spec and the profile it gives.
#[derive(Clone, Debug, PartialEq)]
pub struct RoughnessArg {
    /// The spec as given.
    pub spec: String,
    /// The roughness of a spec that reads no file, validated.
    pub parsed: Option<Roughness>,
}

impl RoughnessArg {
    /// The files the spec reads.
    pub fn files(&self) -> Vec<&Path> {
        if let Some(f) = self.spec.strip_prefix("csv:") {
            return vec![Path::new(f)];
        }
        self.spec
            .strip_prefix("random:")
            .into_iter()
            .flat_map(|b| b.split(','))
            .filter_map(|kv| kv.trim().strip_prefix("spectrum="))
            .filter(|v| *v != "iso3095")
            .map(Path::new)
            .collect()
    }

    /// The roughness: the spec's, or read now from its files (their sizes
    /// checked against `--max-memory` first), validated.
    pub fn roughness(&self) -> Result<Roughness, String> {
        match &self.parsed {
            Some(r) => Ok(r.clone()),
            None => Roughness::parse(&self.spec).map_err(|e| e.to_string()),
        }
    }
}

/// Parses a [`RoughnessArg`]; a spec that reads files is read later, by
/// [`RoughnessArg::roughness`].
pub fn parse_roughness(spec: &str) -> Result<RoughnessArg, String> {
    let mut arg = RoughnessArg {
        spec: spec.to_string(),
        parsed: None,
    };
    if arg.files().iter().any(|f| f.as_os_str().is_empty()) {
        return Err("the spec names an empty file name: give csv:FILE or spectrum=FILE".into());
    }
    if arg.files().is_empty() {
        arg.parsed = Some(Roughness::parse(spec).map_err(|e| e.to_string())?);
    }
    Ok(arg)
}

/// A share from 0 to 1.
pub fn parse_share(text: &str) -> Result<f32, String> {
    match text.trim().parse::<f32>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
        _ => Err("expected a share of the memory from 0 to 1".into()),
    }
}

/// A frequency of 0 Hz or more.
pub fn parse_split_hz(text: &str) -> Result<f32, String> {
    match text.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err("expected a frequency of 0 Hz or more".into()),
    }
}

/// A period in ms, finite and > 0 (at least one time step is checked against the set).
pub fn parse_refresh_ms(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err("expected a period of at least one time step (ms > 0)".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spec_strings_parse_and_bad_ones_say_why() {
        assert_eq!(parse_list("-1.8, 0").unwrap(), List(vec![-1.8, 0.0]));
        assert!(
            parse_list("0,x")
                .unwrap_err()
                .contains("`x` is not a number")
        );
        assert_eq!(parse_source("-0.1").unwrap(), Source::Metres(-0.1));
        assert_eq!(parse_source("mid-span").unwrap().metres(0.6), 0.3);
        assert!(parse_source("middle").is_err());
        assert_eq!(parse_load("constant:-5").unwrap(), LoadArg::Constant(-5.0));
        assert!(matches!(
            parse_load("harmonic:freq=1067,phase=-1.5").unwrap(),
            LoadArg::Harmonic(h) if h.frequency_hz == 1067.0 && h.phase_rad == -1.5
        ));
        assert!(
            parse_load("harmonic:amp=1")
                .unwrap_err()
                .contains("freq=HZ")
        );
        assert!(parse_load("harmonic:freq=-1").unwrap_err().contains(">= 0"));
        assert!(parse_load("cubic:1").unwrap_err().contains("unknown kind"));
        assert!(parse_load("csv:").is_err());
        assert!(
            parse_profile("ramp:from=20,to=30")
                .unwrap_err()
                .contains("accel=")
        );
        assert!(
            parse_profile("ramp:from=20,to=30,accel=5")
                .unwrap()
                .file
                .is_none()
        );
        assert_eq!(parse_share("0.25"), Ok(0.25));
        assert!(parse_share("NaN").is_err() && parse_share("-0.1").is_err());
        assert!(parse_split_hz("-1").is_err());
        assert!(parse_refresh_ms("0").is_err());
        assert_eq!(Blend::default().core(), SpeedBlend::Interpolated);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 256, ..Default::default() })]

        /// Any spec text: a value whose numbers are finite, or an error that
        /// says what is wrong in a short message; never a panic.
        #[test]
        fn any_spec_string_parses_to_finite_values_or_a_short_error(
            kind in proptest::sample::select(vec![
                "harmonic:", "constant:", "csv:", "ramp:", "dip:", "random:", "", "x:",
            ]),
            body in "[a-z_=0-9.,:e+-]{0,40}",
        ) {
            let spec = format!("{kind}{body}");
            let short_error = |e: &str| e.len() < 300 && !e.contains("0000000000000");
            match parse_load(&spec) {
                Ok(LoadArg::Harmonic(h)) => proptest::prop_assert!(
                    h.amplitude_n.is_finite() && h.frequency_hz.is_finite() && h.phase_rad.is_finite()
                ),
                Ok(LoadArg::Constant(v)) => proptest::prop_assert!(v.is_finite()),
                Ok(LoadArg::Csv(f)) => proptest::prop_assert!(!f.as_os_str().is_empty()),
                Err(e) => proptest::prop_assert!(short_error(&e), "{e}"),
            }
            match parse_profile(&spec) {
                Ok(p) => {
                    if let Some(p) = p.given {
                        proptest::prop_assert!(p.validate().is_ok());
                        for t in [0.0, 0.5, 1e3] {
                            proptest::prop_assert!(p.speed_m_per_s(t).is_finite());
                            proptest::prop_assert!(p.distance_m(t).is_finite());
                        }
                    }
                }
                Err(e) => proptest::prop_assert!(short_error(&e), "{e}"),
            }
            if !spec.starts_with("csv:") && !spec.contains("spectrum=") {
                match parse_roughness(&spec) {
                    Ok(r) => proptest::prop_assert!(r.roughness().is_ok_and(|r| r.at_m(0.3).is_finite())),
                    Err(e) => proptest::prop_assert!(short_error(&e), "{e}"),
                }
            }
            if let Ok(l) = parse_list(&body) {
                proptest::prop_assert!(l.0.iter().all(|v| v.is_finite()));
            }
            if let Ok(v) = parse_standstill(&body) {
                proptest::prop_assert!(v.is_finite() && v >= 0.0);
            }
            if let Ok(speeds) = parse_speeds(&body) {
                proptest::prop_assert!(speeds.0.iter().all(|v| v.is_finite()));
            }
        }
    }
}
