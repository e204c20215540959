//! A moving-load scenario: speed, initial load positions, time step and table resolution.

use crate::model::short;
use crate::model::track::{ConfigError, Track};
use crate::table::cost::{self, Cost};
use serde::{Deserialize, Serialize};

/// Longest memory a table may have (the build considers no more), s.
pub const MAX_MEMORY_S: f64 = 1.0;

/// How a table stores its weights (core's own type: `"f32"` or `"i16"` in a scenario file).
pub use railgreen_core::table::Storage;

/// What a table is built for (TOML file or command-line flags).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Speed `V` of the load set, m/s (> 0, towards `+x`); key `speed` in a file.
    #[serde(rename = "speed", alias = "speed_m_per_s")]
    pub speed_m_per_s: f64,
    /// Initial positions `a_i` of the loads, m (any N >= 1); key `loads` in a file.
    #[serde(rename = "loads", alias = "load_positions_m")]
    pub load_positions_m: Vec<f64>,
    /// Time step `dt`, s; or give `samples_per_period` of `frequency_hz` (a file giving both is an error); key `dt`.
    #[serde(default, rename = "dt", alias = "dt_s")]
    pub dt_s: Option<f64>,
    /// Time steps per period of `frequency_hz` (used when `dt` is absent).
    #[serde(default)]
    pub samples_per_period: Option<f64>,
    /// Reference frequency, Hz: sets `dt` with `samples_per_period` and is where the build measures accuracy.
    #[serde(default)]
    pub frequency_hz: Option<f64>,
    /// Accuracy target (relative) that sets the memory length and, if `phases` is absent, the phase count.
    #[serde(default = "default_accuracy")]
    pub accuracy: f64,
    /// Number of stored phases per sleeper bay (default: chosen from `accuracy`).
    #[serde(default)]
    pub phases: Option<usize>,
    /// Memory length `T`, s (default: chosen from `accuracy`); key `memory` in a file.
    #[serde(default, rename = "memory", alias = "memory_s")]
    pub memory_s: Option<f64>,
    /// Storage precision.
    #[serde(default = "default_storage")]
    pub storage: Storage,
    /// Receiver grid points per bay of the Green's functions (spatial resolution before interpolation).
    #[serde(default = "default_points")]
    pub points_per_bay: usize,
    /// How the memory beyond the full-rate head is stored.
    #[serde(default)]
    pub tail: TailKind,
}

/// How a table stores the memory beyond its full-rate head.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TailKind {
    /// A recursive tail (damped modes fitted to the rows): O(modes) per step.
    #[default]
    Modal,
    /// The whole memory at full rate (the version-1 layout, M = 0).
    None,
}

fn default_accuracy() -> f64 {
    1e-3
}
fn default_storage() -> Storage {
    Storage::F32
}
fn default_points() -> usize {
    64
}

/// Default steps per period of the reference frequency.
pub const DEFAULT_SAMPLES_PER_PERIOD: f64 = 32.0;

/// Fewer steps per period of the reference frequency than this draw a warning.
pub const WARN_SAMPLES_PER_PERIOD: f64 = 8.0;

impl Scenario {
    /// The paper's scenario: two loads 1.8 m apart at `speed`, 32 steps per period of 1067 Hz.
    pub fn paper(speed: f64) -> Self {
        Scenario {
            speed_m_per_s: speed,
            load_positions_m: vec![0.0, 1.8],
            dt_s: None,
            samples_per_period: Some(DEFAULT_SAMPLES_PER_PERIOD),
            frequency_hz: Some(1067.0),
            accuracy: 1e-3,
            phases: None,
            memory_s: None,
            storage: Storage::F32,
            points_per_bay: 64,
            tail: TailKind::Modal,
        }
    }

    /// Parse and validate TOML.
    pub fn from_toml_str(text: &str, bay_m: f64) -> Result<Self, ConfigError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ConfigError {
            field: String::new(),
            message: format!(
                "malformed scenario file: {}",
                crate::model::track::toml_error(text, &e)
            ),
        })?;
        if let (Some(dt), Some(n)) = (s.dt_s, s.samples_per_period) {
            return Err(err(
                "dt",
                &format!(
                    "{} conflicts with `samples_per_period` = {}: both set the time step \
                     (dt = 1 / (samples_per_period x frequency_hz)); give one of them",
                    short(dt),
                    short(n)
                ),
            ));
        }
        s.validate(bay_m)?;
        Ok(s)
    }

    /// Canonical TOML text (provenance hash input).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// The time step, s.
    pub fn dt_s(&self) -> Result<f64, ConfigError> {
        match (self.dt_s, self.samples_per_period, self.frequency_hz) {
            (Some(dt), _, _) => Ok(dt),
            (None, Some(n), Some(f)) => Ok(1.0 / (n * f)),
            (None, None, Some(f)) => Ok(1.0 / (DEFAULT_SAMPLES_PER_PERIOD * f)),
            _ => Err(err(
                "dt",
                "missing: give `dt`, or `frequency_hz` (and `samples_per_period`)",
            )),
        }
    }

    /// The reference frequency on `track`, Hz: `frequency_hz`, else the
    /// rail's pinned-pinned frequency over one bay (what the build uses).
    pub fn reference_frequency_hz(&self, track: &Track) -> f64 {
        self.frequency_hz.unwrap_or_else(|| {
            crate::model::beam::Beam::new(&track.rail).pinned_pinned_span_hz(track.support.d)
        })
    }

    /// [`Scenario::validate`] on `track`, and the time step against the
    /// reference frequency (also the implicit one): an error at or above the
    /// Nyquist frequency `1/(2 dt)`; the warnings to print (fewer than
    /// [`WARN_SAMPLES_PER_PERIOD`] steps per period).
    pub fn validate_for(&self, track: &Track) -> Result<Vec<String>, ConfigError> {
        self.validate(track.support.d)?;
        let f = self.reference_frequency_hz(track);
        let what = if self.frequency_hz.is_some() {
            format!("`frequency_hz` = {} Hz", short(f))
        } else {
            format!(
                "{f:.1} Hz (the rail's pinned-pinned frequency, as `frequency_hz` is not given)"
            )
        };
        let mut warnings = sampling(&what, f, self.dt_s()?)?;
        validate_speed_on(track, self.speed_m_per_s)?;
        if let Ok(critical) = crate::model::track_info::critical_speed_m_per_s(track) {
            if self.speed_m_per_s >= 0.5 * critical {
                warnings.push(format!(
                    "`speed` = {} m/s is {:.0} % of the track's critical speed (about {critical:.0} \
                     m/s): the response grows and rings long there; check the memory and the \
                     estimated error",
                    self.speed_m_per_s,
                    100.0 * self.speed_m_per_s / critical
                ));
            }
        }
        for (i, a) in self.load_positions_m.iter().enumerate() {
            if let Some(j) = self.load_positions_m[i + 1..]
                .iter()
                .position(|b| (a - b).abs() < 1e-9)
            {
                warnings.push(format!(
                    "`loads[{i}]` and `loads[{}]` stand at the same position {a} m: they act as \
                     one load of their summed force (give it once)",
                    i + 1 + j
                ));
            }
        }
        Ok(warnings)
    }

    /// Check every value: finite and within [`SPEED_RANGE_M_PER_S`],
    /// [`DT_RANGE_S`], [`FREQUENCY_RANGE_HZ`], [`SAMPLES_PER_PERIOD_RANGE`],
    /// [`MEMORY_RANGE_S`], [`ACCURACY_RANGE`] and the load position range
    /// [`MAX_LOAD_POSITION_M`]; the same rules for every speed of a set.
    pub fn validate(&self, bay_m: f64) -> Result<(), ConfigError> {
        validate_speed(self.speed_m_per_s)?;
        for (name, v, (lo, hi), unit) in [
            ("dt", self.dt_s, DT_RANGE_S, "s"),
            (
                "samples_per_period",
                self.samples_per_period,
                SAMPLES_PER_PERIOD_RANGE,
                "steps",
            ),
            ("frequency_hz", self.frequency_hz, FREQUENCY_RANGE_HZ, "Hz"),
            ("memory", self.memory_s, MEMORY_RANGE_S, "s"),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && (lo..=hi).contains(&v)) {
                    return Err(err(
                        name,
                        &format!(
                            "{} is outside [{}, {}] {unit}",
                            short(v),
                            short(lo),
                            short(hi)
                        ),
                    ));
                }
            }
        }
        if self.load_positions_m.is_empty() {
            return Err(err("loads", "needs at least one load position"));
        }
        if self.load_positions_m.len() > 64 {
            return Err(err(
                "loads",
                &format!("{} loads; at most 64", self.load_positions_m.len()),
            ));
        }
        if let Some((k, a)) = self
            .load_positions_m
            .iter()
            .enumerate()
            .find(|(_, a)| !(a.is_finite() && a.abs() <= MAX_LOAD_POSITION_M))
        {
            return Err(err(
                &format!("loads[{k}]"),
                &format!(
                    "must be finite and within ±{} m, got {}",
                    short(MAX_LOAD_POSITION_M),
                    short(*a)
                ),
            ));
        }
        let dt = self.dt_s()?;
        if !(dt.is_finite() && (DT_RANGE_S.0..=DT_RANGE_S.1).contains(&dt)) {
            // Only a time step from the frequency and steps per period gets here.
            return Err(err(
                "frequency_hz",
                &format!(
                    "the time step 1 / (`samples_per_period` x `frequency_hz`) = {} s is outside \
                     [{}, {}] s",
                    short(dt),
                    short(DT_RANGE_S.0),
                    short(DT_RANGE_S.1)
                ),
            ));
        }
        if let Some(f) = self.frequency_hz {
            sampling(&format!("`frequency_hz` = {} Hz", short(f)), f, dt)?;
        }
        if self.speed_m_per_s * dt >= bay_m {
            return Err(err(
                "dt",
                &format!(
                    "the loads would move {:.4} m per step, more than a sleeper bay ({bay_m} m)",
                    self.speed_m_per_s * dt
                ),
            ));
        }
        if !(self.accuracy.is_finite()
            && self.accuracy >= ACCURACY_RANGE.0
            && self.accuracy < ACCURACY_RANGE.1)
        {
            return Err(err(
                "accuracy",
                &format!(
                    "must be in [{}, {}), got {}",
                    short(ACCURACY_RANGE.0),
                    short(ACCURACY_RANGE.1),
                    short(self.accuracy)
                ),
            ));
        }
        if let Some(p) = self.phases {
            if !(1..=4096).contains(&p) {
                return Err(err("phases", &format!("must be in 1..=4096, got {p}")));
            }
        }
        if !(8..=1024).contains(&self.points_per_bay) {
            return Err(err(
                "points_per_bay",
                &format!("must be in 8..=1024, got {}", self.points_per_bay),
            ));
        }
        Ok(())
    }
}

/// The speeds a table is built for, m/s: a crawl to well above any train
/// (the rail's shear-wave speed is checked on the track, by
/// [`Scenario::validate_for`]). Below the lowest a load barely moves over a
/// step; a set's kernel takes such speeds as a standstill.
pub const SPEED_RANGE_M_PER_S: (f64, f64) = (0.1, 1e4);
/// Time steps accepted, s (within these a step too fine or too coarse for
/// the scenario is refused by the Nyquist and bay checks, or by the build's
/// cost estimate before any work).
pub const DT_RANGE_S: (f64, f64) = (1e-12, 1.0);
/// Reference frequencies accepted, Hz.
pub const FREQUENCY_RANGE_HZ: (f64, f64) = (1e-3, 1e12);
/// Steps per period of the reference frequency accepted (at or below 2 is
/// refused as at or above Nyquist).
pub const SAMPLES_PER_PERIOD_RANGE: (f64, f64) = (1e-3, 1e6);
/// Memory lengths accepted, s.
/// (a long one is refused by the build's cost estimate before any work).
pub const MEMORY_RANGE_S: (f64, f64) = (1e-6, 1e9);
/// Accuracy targets accepted (relative), from the smallest to the largest (excluded).
pub const ACCURACY_RANGE: (f64, f64) = (1e-9, 0.5);
/// Farthest initial load position accepted, m from 0.
pub const MAX_LOAD_POSITION_M: f64 = 1e4;

/// Checks one speed of a scenario or a set against [`SPEED_RANGE_M_PER_S`]
/// (field `speed`).
pub fn validate_speed(v: f64) -> Result<(), ConfigError> {
    let (lo, hi) = SPEED_RANGE_M_PER_S;
    if !(v.is_finite() && v > 0.0) {
        return Err(err("speed", &format!("must be > 0 m/s, got {}", short(v))));
    }
    if !(lo..=hi).contains(&v) {
        return Err(err(
            "speed",
            &format!(
                "{} m/s is outside [{}, {}] m/s (a table's speed; lower speeds are a standstill \
                 for a set's kernel)",
                short(v),
                short(lo),
                short(hi)
            ),
        ));
    }
    Ok(())
}

/// [`validate_speed`], and the speed below the rail's shear-wave speed on `track`.
pub fn validate_speed_on(track: &Track, v: f64) -> Result<(), ConfigError> {
    validate_speed(v)?;
    let shear = crate::model::track_info::shear_wave_speed_m_per_s(track);
    if v >= shear {
        return Err(err(
            "speed",
            &format!(
                "{} m/s is at or above the rail's shear-wave speed {} m/s: no rail vehicle \
                 moves that fast and the Timoshenko rail model does not hold there",
                short(v),
                short(shear.round())
            ),
        ));
    }
    Ok(())
}

impl Scenario {
    /// A lower bound of what building this scenario's table costs, known
    /// before any solve (the memory probes and the Green's matrices of the
    /// given memory, or of 10 ms, at the given phases or 4): what a set of
    /// many speeds is checked against before its first table is built.
    pub fn build_cost_floor(&self, bay_m: f64) -> Result<Cost, ConfigError> {
        let dt = self.dt_s()?;
        let positions = &self.load_positions_m;
        let receivers = 2.0 * crate::green::matrix::load_distances(positions).len() as f64;
        let observe_s = MAX_MEMORY_S.max(2.0 * self.memory_s.unwrap_or(0.0));
        let probes = cost::memory_probes(observe_s, dt, receivers);
        let lags = (self.memory_s.unwrap_or(0.01) / dt).ceil().max(2.0);
        let matrices = cost::green_matrices(
            positions.len(),
            crate::green::matrix::load_span_m(positions),
            self.speed_m_per_s,
            dt,
            lags,
            self.phases.unwrap_or(4) as f64,
            bay_m,
            self.points_per_bay,
        );
        Ok(Cost {
            bytes: probes.bytes.max(matrices.bytes),
            seconds: probes.seconds + matrices.seconds,
        })
    }
}

/// The time step `dt` against the reference frequency `f` (described by
/// `what`): an error at or above Nyquist, else the warnings.
fn sampling(what: &str, f: f64, dt: f64) -> Result<Vec<String>, ConfigError> {
    let steps = 1.0 / (f * dt);
    let advice = "raise `samples_per_period` or lower `dt`";
    if steps <= 2.0 * (1.0 + 1e-12) {
        return Err(err(
            "frequency_hz",
            &format!(
                "the reference frequency {what} is at or above the Nyquist frequency 1/(2 dt) = \
                 {:.1} Hz of the time step `dt` = {dt:.4e} s ({steps:.3} steps per period): give \
                 more than 2 steps per period ({advice}; {WARN_SAMPLES_PER_PERIOD} or more for an \
                 accurate table)",
                0.5 / dt
            ),
        ));
    }
    if steps < WARN_SAMPLES_PER_PERIOD {
        return Ok(vec![format!(
            "the time step `dt` = {dt:.4e} s gives {steps:.3} steps per period of the reference \
             frequency {what}, fewer than {WARN_SAMPLES_PER_PERIOD}: the table resolves that \
             frequency poorly ({advice})"
        )]);
    }
    Ok(Vec::new())
}

fn err(field: &str, message: &str) -> ConfigError {
    ConfigError {
        field: field.into(),
        message: message.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_scenario_round_trips() {
        let s = Scenario::paper(20.0);
        s.validate(0.6).unwrap();
        assert_eq!(Scenario::from_toml_str(&s.to_toml(), 0.6).unwrap(), s);
        assert!((s.dt_s().unwrap() - 1.0 / (32.0 * 1067.0)).abs() < 1e-15);
    }

    #[test]
    fn unit_suffixed_keys_are_aliases_and_hash_the_same() {
        let short = "speed = 20\nloads = [0, 1.8]\ndt = 1e-4\nmemory = 0.05";
        let long = "speed_m_per_s = 20\nload_positions_m = [0, 1.8]\ndt_s = 1e-4\nmemory_s = 0.05";
        let (a, b) = (
            Scenario::from_toml_str(short, 0.6).unwrap(),
            Scenario::from_toml_str(long, 0.6).unwrap(),
        );
        assert_eq!(a, b);
        assert_eq!(
            (a.speed_m_per_s, a.dt_s, a.memory_s),
            (20.0, Some(1e-4), Some(0.05))
        );
        // the canonical file (whose hash the table stores) keeps the short keys
        assert_eq!(a.to_toml(), b.to_toml());
        assert!(
            a.to_toml()
                .starts_with("speed = 20.0\nloads = [0.0, 1.8]\n"),
            "{}",
            a.to_toml()
        );
    }

    #[test]
    fn bad_values_name_the_field() {
        let e = Scenario::from_toml_str("speed = -1\nloads = [0]\ndt = 1e-4", 0.6).unwrap_err();
        assert_eq!(e.field, "speed");
        let e = Scenario::from_toml_str("speed = 20\nloads = []\ndt = 1e-4", 0.6).unwrap_err();
        assert_eq!(e.field, "loads");
        let e = Scenario::from_toml_str("speed = 20\nloads = [0]\ndt = 0.1", 0.6).unwrap_err();
        assert_eq!(e.field, "dt");
        let e = Scenario::from_toml_str("speed = 20\nloads = [0]", 0.6).unwrap_err();
        assert_eq!(e.field, "dt");
        let e = Scenario::from_toml_str("speed = 20\nloads = [0]\ndt = 1e-4\nspeeed = 3", 0.6)
            .unwrap_err();
        assert!(e.message.contains("speeed"));
    }

    #[test]
    fn a_file_giving_both_dt_and_samples_per_period_is_a_conflict() {
        let text =
            "speed = 20\nloads = [0]\ndt = 1e-4\nfrequency_hz = 1067\nsamples_per_period = 16";
        let e = Scenario::from_toml_str(text, 0.6).unwrap_err();
        assert_eq!(e.field, "dt");
        assert!(e.message.contains("`samples_per_period` = 16"), "{e}");
        // dt with a reference frequency alone is fine (the frequency is where accuracy is measured).
        let s = Scenario::from_toml_str(
            "speed = 20\nloads = [0]\ndt = 1e-4\nfrequency_hz = 1067",
            0.6,
        );
        assert_eq!(s.unwrap().dt_s().unwrap(), 1e-4);
    }

    #[test]
    fn reference_frequency_at_or_above_nyquist_is_rejected_and_coarse_sampling_warned() {
        let t = Track::paper();
        let mut s = Scenario::paper(20.0);
        for spp in [1.0, 2.0, 1.5] {
            s.samples_per_period = Some(spp);
            let e = s.validate_for(&t).unwrap_err();
            assert_eq!(e.field, "frequency_hz", "{spp}");
            assert!(e.message.contains("Nyquist"), "{e}");
        }
        // dt = 0.0074 s at 1067 Hz: 0.13 steps per period.
        s.samples_per_period = None;
        s.dt_s = Some(0.0074);
        let e = s.validate(0.6).unwrap_err();
        assert!(
            e.message.contains("Nyquist") && e.message.contains("`dt`"),
            "{e}"
        );
        // Without frequency_hz the reference is the pinned-pinned frequency (~1 kHz here).
        s.frequency_hz = None;
        assert_eq!(s.validate_for(&t).unwrap_err().field, "frequency_hz");
        s.dt_s = None;
        s.frequency_hz = Some(1067.0);
        s.samples_per_period = Some(4.0);
        let w = s.validate_for(&t).unwrap();
        assert!(
            w.len() == 1 && w[0].contains("4.000 steps per period"),
            "{w:?}"
        );
        s.samples_per_period = Some(8.0);
        assert!(s.validate_for(&t).unwrap().is_empty());
    }
}
