//! Track parameters: Timoshenko rail on discrete 5-DOF supports, from TOML or a preset.
//!
//! Every quantity is SI. The TOML keys are the symbols of the paper (and of
//! `DESIGN.md` §2) so that a track engineer can type them from a data sheet;
//! the doc comment of each field gives the unit. Optional layers may be left
//! out of a file: no `[support.ballast]` mass means a massless ballast node,
//! no `[support.subgrade]` means rigid ground under the ballast, no
//! `[support.ballast]` at all means the sleeper rests on rigid ground (the
//! ground holds it fixed, so the support is the pad on rigid ground and the
//! sleeper's parameters have no effect), and no `[support.sleeper]` means the
//! pad sits on rigid ground (the one-layer track of the literature).

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::model::short;

pub use crate::model::support::{Ballast, Pad, Sleeper, Subgrade, Support};

/// The uniform rail (one rail; the loads are per rail).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rail {
    /// Mass per unit length `m`, kg/m.
    pub m: f64,
    /// Cross-section area `S`, m².
    #[serde(rename = "S")]
    pub s: f64,
    /// Second moment of area `I`, m⁴.
    #[serde(rename = "I")]
    pub i: f64,
    /// Density `rho`, kg/m³ (rotary inertia `rho I`).
    pub rho: f64,
    /// Young's modulus `E`, Pa.
    #[serde(rename = "E")]
    pub e: f64,
    /// Shear modulus `mu`, Pa.
    pub mu: f64,
    /// Timoshenko shear coefficient `kappa`, dimensionless.
    pub kappa: f64,
    /// Distance `h` from the rail centroid down to the pad, m.
    pub h: f64,
    /// Loss factor of the rail steel (complex `E` and `mu`), dimensionless.
    #[serde(default)]
    pub eta: f64,
}

/// The whole track: rail and the support repeated every `support.d`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Track {
    /// Free-text name.
    #[serde(default)]
    pub name: String,
    /// The rail.
    pub rail: Rail,
    /// The support at every sleeper.
    pub support: Support,
}

/// A configuration value that is missing, malformed or unphysical.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{message}", if .field.is_empty() { String::new() } else { format!("{}: ", .field) })]
pub struct ConfigError {
    /// Dotted path of the offending field, e.g. `support.pad.kr`.
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

/// Names of the built-in track presets.
pub const PRESETS: &[&str] = &["paper", "pad-sleeper-ballast", "one-layer"];

impl Track {
    /// The paper's track (Mazilu et al., numeric application; DESIGN.md §2).
    pub fn paper() -> Self {
        Track {
            name: "paper".into(),
            rail: Rail {
                m: 60.0,
                s: 7.69e-3,
                i: 30.55e-6,
                rho: 7850.0,
                e: 210e9,
                mu: 81e9,
                kappa: 0.4,
                h: 0.08,
                eta: 0.0,
            },
            support: Support {
                d: 0.6,
                eta: 0.0,
                pad: Pad {
                    kx: 50e6,
                    cx: 10e3,
                    kr: 280e6,
                    cr: 30e3,
                    k_alpha: 597e3,
                    c_alpha: 64.0,
                    eta: None,
                },
                sleeper: Some(Sleeper {
                    ms: 145.0,
                    js: 1.28,
                    h1: 0.116,
                }),
                ballast: Some(Ballast {
                    mb: 2500.0,
                    kb: 120e6,
                    cb: 70e3,
                    kl: 39.6e6,
                    cl: 52e3,
                    k_beta: 0.0,
                    c_beta: 0.0,
                    eta: None,
                }),
                subgrade: Some(Subgrade {
                    ks: 60e6,
                    cs: 150e3,
                    ks1: 100e6,
                    cs1: 600e3,
                    eta: None,
                }),
            },
        }
    }

    /// The classic three-layer track of the literature: pad, sleeper, ballast spring on rigid ground.
    pub fn pad_sleeper_ballast() -> Self {
        let mut t = Self::paper();
        t.name = "pad-sleeper-ballast".into();
        if let Some(b) = t.support.ballast.as_mut() {
            b.mb = 0.0;
        }
        t.support.subgrade = None;
        t
    }

    /// Rail on pads on rigid ground (one support layer).
    pub fn one_layer() -> Self {
        let mut t = Self::paper();
        t.name = "one-layer".into();
        t.support.sleeper = None;
        t.support.ballast = None;
        t.support.subgrade = None;
        t.support.pad.k_alpha = 0.0;
        t.support.pad.c_alpha = 0.0;
        t
    }

    /// A built-in preset by name.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(Self::paper()),
            "pad-sleeper-ballast" => Some(Self::pad_sleeper_ballast()),
            "one-layer" => Some(Self::one_layer()),
            _ => None,
        }
    }

    /// Parse and validate a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let t: Track = toml::from_str(text).map_err(|e| ConfigError {
            field: String::new(),
            message: format!("malformed track file: {}", toml_error(text, &e)),
        })?;
        t.validate()?;
        Ok(t)
    }

    /// A preset name or a path to a TOML file.
    pub fn load(spec: &str) -> Result<Self, ConfigError> {
        if let Some(t) = Self::preset(spec) {
            return Ok(t);
        }
        let path = Path::new(spec);
        if path.is_file() {
            crate::model::input::check_size(path).map_err(|message| ConfigError {
                field: String::new(),
                message: format!("track {message}"),
            })?;
        }
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            field: String::new(),
            message: format!(
                "track `{spec}` is neither a preset ({}) nor a readable file: {e}",
                PRESETS.join(", ")
            ),
        })?;
        Self::from_toml_str(&text).map_err(|mut e| {
            e.message = match e.message.strip_prefix("malformed track file: ") {
                Some(rest) => format!("malformed track file {spec}: {rest}"),
                None => format!("{} (in {spec})", e.message),
            };
            e
        })
    }

    /// TOML text of these parameters (the schema of the files).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// A 64-bit FNV-1a hash of the canonical parameter values (table provenance).
    pub fn hash64(&self) -> u64 {
        railgreen_core::table::fnv1a64(self.to_toml().as_bytes())
    }

    /// Check every value: finite, of physical sign, consistent.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let r = &self.rail;
        positive("rail.m", r.m)?;
        positive("rail.S", r.s)?;
        positive("rail.I", r.i)?;
        positive("rail.rho", r.rho)?;
        positive("rail.E", r.e)?;
        positive("rail.mu", r.mu)?;
        positive("rail.kappa", r.kappa)?;
        non_negative("rail.h", r.h)?;
        loss("rail.eta", r.eta)?;
        let s = &self.support;
        positive("support.d", s.d)?;
        loss("support.eta", s.eta)?;
        let p = &s.pad;
        non_negative("support.pad.kx", p.kx)?;
        non_negative("support.pad.cx", p.cx)?;
        positive("support.pad.kr", p.kr)?;
        non_negative("support.pad.cr", p.cr)?;
        non_negative("support.pad.k_alpha", p.k_alpha)?;
        non_negative("support.pad.c_alpha", p.c_alpha)?;
        layer_loss("support.pad.eta", p.eta)?;
        if let Some(sl) = &s.sleeper {
            positive("support.sleeper.Ms", sl.ms)?;
            positive("support.sleeper.Js", sl.js)?;
            non_negative("support.sleeper.h1", sl.h1)?;
        } else if s.ballast.is_some() || s.subgrade.is_some() {
            return Err(ConfigError {
                field: "support.sleeper".into(),
                message: "missing: a ballast or subgrade needs a sleeper to carry".into(),
            });
        }
        if let Some(b) = &s.ballast {
            non_negative("support.ballast.Mb", b.mb)?;
            positive("support.ballast.kb", b.kb)?;
            non_negative("support.ballast.cb", b.cb)?;
            non_negative("support.ballast.kl", b.kl)?;
            non_negative("support.ballast.cl", b.cl)?;
            non_negative("support.ballast.k_beta", b.k_beta)?;
            non_negative("support.ballast.c_beta", b.c_beta)?;
            layer_loss("support.ballast.eta", b.eta)?;
        } else if s.subgrade.is_some() {
            return Err(ConfigError {
                field: "support.ballast".into(),
                message: "missing: a subgrade needs a ballast layer above it".into(),
            });
        }
        if let Some(g) = &s.subgrade {
            positive("support.subgrade.ks", g.ks)?;
            non_negative("support.subgrade.cs", g.cs)?;
            non_negative("support.subgrade.ks1", g.ks1)?;
            non_negative("support.subgrade.cs1", g.cs1)?;
            layer_loss("support.subgrade.eta", g.eta)?;
            if g.ks1 > 0.0 && g.cs1 == 0.0 {
                return Err(ConfigError {
                    field: "support.subgrade.cs1".into(),
                    message: "must be > 0 when ks1 > 0 (a Maxwell element needs its dashpot)"
                        .into(),
                });
            }
        }
        if s.sleeper.is_some() && s.ballast.is_some() {
            // The sleeper's longitudinal/rotational pair must be held statically
            // (on rigid ground, without a ballast, the ground holds it).
            let k = crate::model::support::SupportModel::new(&self.support, self.rail.h)
                .static_internal_min_eigenvalue();
            if k.is_none_or(|det| det <= 0.0) {
                return Err(ConfigError {
                    field: "support".into(),
                    message: "the sleeper has no static stiffness in some direction: give \
                              pad.kx and one of pad.k_alpha, ballast.kl, ballast.k_beta"
                        .into(),
                });
            }
        }
        self.validate_magnitudes()
    }

    /// Values of the right sign but outside what a railway track can have,
    /// where the model's arithmetic breaks down (a bay whose waves overflow,
    /// a stiffness that cancels the others out of the static system, a
    /// density or modulus so small that the rail's waves have no finite
    /// speed): every value within [`RANGES`] (a zero is accepted where the
    /// field may be 0).
    fn validate_magnitudes(&self) -> Result<(), ConfigError> {
        for (field, value) in self.values() {
            let Some(range) = RANGES.iter().find(|r| r.field == field) else {
                continue;
            };
            if value == 0.0 && range.zero_ok {
                continue;
            }
            within(field, value, range.lo, range.hi, range.unit)?;
        }
        if let Some(g) = &self.support.subgrade {
            if g.ks1 > 0.0 {
                within(
                    "support.subgrade.cs1",
                    g.cs1,
                    1.0,
                    MAX_DAMPING,
                    "N s/m (the dashpot of a Maxwell element with ks1 > 0)",
                )?;
            }
        }
        Ok(())
    }

    /// Every numeric field with its dotted TOML name (the optional layers' when present).
    pub fn values(&self) -> Vec<(&'static str, f64)> {
        let r = &self.rail;
        let s = &self.support;
        let p = &s.pad;
        let mut v = vec![
            ("rail.m", r.m),
            ("rail.S", r.s),
            ("rail.I", r.i),
            ("rail.rho", r.rho),
            ("rail.E", r.e),
            ("rail.mu", r.mu),
            ("rail.kappa", r.kappa),
            ("rail.h", r.h),
            ("rail.eta", r.eta),
            ("support.d", s.d),
            ("support.eta", s.eta),
            ("support.pad.kx", p.kx),
            ("support.pad.cx", p.cx),
            ("support.pad.kr", p.kr),
            ("support.pad.cr", p.cr),
            ("support.pad.k_alpha", p.k_alpha),
            ("support.pad.c_alpha", p.c_alpha),
        ];
        if let Some(sl) = &s.sleeper {
            v.extend([
                ("support.sleeper.Ms", sl.ms),
                ("support.sleeper.Js", sl.js),
                ("support.sleeper.h1", sl.h1),
            ]);
        }
        if let Some(b) = &s.ballast {
            v.extend([
                ("support.ballast.Mb", b.mb),
                ("support.ballast.kb", b.kb),
                ("support.ballast.cb", b.cb),
                ("support.ballast.kl", b.kl),
                ("support.ballast.cl", b.cl),
                ("support.ballast.k_beta", b.k_beta),
                ("support.ballast.c_beta", b.c_beta),
            ]);
        }
        if let Some(g) = &s.subgrade {
            v.extend([
                ("support.subgrade.ks", g.ks),
                ("support.subgrade.cs", g.cs),
                ("support.subgrade.ks1", g.ks1),
                ("support.subgrade.cs1", g.cs1),
            ]);
        }
        v
    }
}

/// The accepted range of a track field.
#[derive(Debug, Clone, Copy)]
pub struct Range {
    /// Dotted TOML name.
    pub field: &'static str,
    /// Smallest accepted value (other than 0 when `zero_ok`).
    pub lo: f64,
    /// Largest accepted value.
    pub hi: f64,
    /// 0 is accepted too (the element is absent).
    pub zero_ok: bool,
    /// The unit and what the value is, for messages.
    pub unit: &'static str,
}

const fn range(field: &'static str, lo: f64, hi: f64, zero_ok: bool, unit: &'static str) -> Range {
    Range {
        field,
        lo,
        hi,
        zero_ok,
        unit,
    }
}

/// Largest support damping accepted, N s/m or N m s/rad.
pub const MAX_DAMPING: f64 = 1e10;
/// Smallest non-zero support stiffness accepted, N/m or N m/rad.
pub const MIN_STIFFNESS: f64 = 1.0;
/// Smallest vertical stiffness of a layer that carries the load, N/m.
pub const MIN_VERTICAL_STIFFNESS: f64 = 1e3;

/// The physically meaningful range of every numeric track field: a rail
/// of steel or any material within a factor ~100 of it, supports from a
/// soft mat to a rigid fastening. Beyond these the model's arithmetic
/// (waves over a bay, the static system of the support) breaks down.
pub const RANGES: &[Range] = &[
    range("rail.m", 1.0, 1e3, false, "kg/m (a rail's mass per metre)"),
    range("rail.S", 1e-5, 1.0, false, "m² (a rail's cross-section)"),
    range(
        "rail.I",
        1e-9,
        1e-2,
        false,
        "m⁴ (a rail's second moment of area)",
    ),
    range("rail.rho", 100.0, 1e5, false, "kg/m³ (a density)"),
    range("rail.E", 1e8, 1e13, false, "Pa (a Young's modulus)"),
    range("rail.mu", 1e7, 1e13, false, "Pa (a shear modulus)"),
    range("rail.kappa", 1e-3, 1.0, false, "(a shear coefficient)"),
    range("rail.h", 0.0, 1.0, true, "m"),
    range(
        "support.d",
        0.01,
        MAX_BAY_M,
        false,
        "m (a sleeper bay; over longer bays the rail's evanescent waves overflow)",
    ),
    range("support.pad.kx", MIN_STIFFNESS, MAX_STIFFNESS, true, "N/m"),
    range("support.pad.cx", 0.0, MAX_DAMPING, true, "N s/m"),
    range(
        "support.pad.kr",
        MIN_VERTICAL_STIFFNESS,
        MAX_STIFFNESS,
        false,
        "N/m",
    ),
    range("support.pad.cr", 0.0, MAX_DAMPING, true, "N s/m"),
    range(
        "support.pad.k_alpha",
        MIN_STIFFNESS,
        MAX_STIFFNESS,
        true,
        "N m/rad",
    ),
    range("support.pad.c_alpha", 0.0, MAX_DAMPING, true, "N m s/rad"),
    range(
        "support.sleeper.Ms",
        1.0,
        1e4,
        false,
        "kg (a sleeper's mass per rail)",
    ),
    range(
        "support.sleeper.Js",
        1e-3,
        1e3,
        false,
        "kg m² (a sleeper's rotary inertia)",
    ),
    range("support.sleeper.h1", 0.0, 1.0, true, "m"),
    range("support.ballast.Mb", 1.0, 1e6, true, "kg"),
    range(
        "support.ballast.kb",
        MIN_VERTICAL_STIFFNESS,
        MAX_STIFFNESS,
        false,
        "N/m",
    ),
    range("support.ballast.cb", 0.0, MAX_DAMPING, true, "N s/m"),
    range(
        "support.ballast.kl",
        MIN_STIFFNESS,
        MAX_STIFFNESS,
        true,
        "N/m",
    ),
    range("support.ballast.cl", 0.0, MAX_DAMPING, true, "N s/m"),
    range(
        "support.ballast.k_beta",
        MIN_STIFFNESS,
        MAX_STIFFNESS,
        true,
        "N m/rad",
    ),
    range(
        "support.ballast.c_beta",
        0.0,
        MAX_DAMPING,
        true,
        "N m s/rad",
    ),
    range(
        "support.subgrade.ks",
        MIN_VERTICAL_STIFFNESS,
        MAX_STIFFNESS,
        false,
        "N/m",
    ),
    range("support.subgrade.cs", 0.0, MAX_DAMPING, true, "N s/m"),
    range(
        "support.subgrade.ks1",
        MIN_STIFFNESS,
        MAX_STIFFNESS,
        true,
        "N/m",
    ),
    range("support.subgrade.cs1", 0.0, MAX_DAMPING, true, "N s/m"),
];

/// A TOML error of `text` as `line L, column C, key `a.b`: message`: where
/// the error's span starts, and the key of that line under the table header in
/// effect there (or the header, on a header line).
pub(crate) fn toml_error(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message();
    let Some(span) = e.span() else {
        return msg.to_string();
    };
    let mut start = span.start.min(text.len());
    while !text.is_char_boundary(start) {
        start -= 1;
    }
    let before = &text[..start];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = before.matches('\n').count() + 1;
    let column = before[line_start..].chars().count() + 1;
    let header = |l: &str| {
        let l = l.trim();
        l.starts_with('[')
            .then(|| l.trim_matches(|c| c == '[' || c == ']').trim().to_string())
    };
    let this_line = text[line_start..].lines().next().unwrap_or("");
    let key = header(this_line).or_else(|| {
        let table = before[..line_start].lines().rev().find_map(header);
        let key = this_line.split_once('=')?.0.trim();
        (!key.is_empty()).then(|| match table {
            Some(t) if !t.is_empty() => format!("{t}.{key}"),
            _ => key.to_string(),
        })
    });
    match key {
        Some(k) => format!("line {line}, column {column}, key `{k}`: {msg}"),
        None => format!("line {line}, column {column}: {msg}"),
    }
}

/// 64-bit FNV-1a hash of any text (used for scenario provenance).
pub fn hash_text(text: &str) -> u64 {
    railgreen_core::table::fnv1a64(text.as_bytes())
}

fn check(field: &str, value: f64, ok: bool, rule: &str) -> Result<(), ConfigError> {
    if !value.is_finite() {
        return Err(ConfigError {
            field: field.into(),
            message: format!("must be finite, got {value}"),
        });
    }
    if !ok {
        return Err(ConfigError {
            field: field.into(),
            message: format!("must be {rule}, got {}", short(value)),
        });
    }
    Ok(())
}

/// Longest sleeper bay accepted, m.
pub const MAX_BAY_M: f64 = 5.0;
/// Largest support stiffness accepted, N/m or N m/rad (rail pads are 1e7..1e10 N/m).
pub const MAX_STIFFNESS: f64 = 1e12;

/// `v` in `[lo, hi]` (`unit` names its unit in the message).
fn within(field: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<(), ConfigError> {
    if (lo..=hi).contains(&v) {
        return Ok(());
    }
    Err(ConfigError {
        field: field.into(),
        message: format!(
            "{} is outside the physically meaningful range [{}, {}] {unit}",
            short(v),
            short(lo),
            short(hi)
        ),
    })
}

fn positive(field: &str, v: f64) -> Result<(), ConfigError> {
    check(field, v, v > 0.0, "> 0")
}

fn non_negative(field: &str, v: f64) -> Result<(), ConfigError> {
    check(field, v, v >= 0.0, ">= 0")
}

fn loss(field: &str, v: f64) -> Result<(), ConfigError> {
    check(field, v, (0.0..1.0).contains(&v), "in [0, 1)")
}

/// A layer's own loss factor, when given: `>= 0` (ballast loss factors reach 1).
fn layer_loss(field: &str, v: Option<f64>) -> Result<(), ConfigError> {
    v.map_or(Ok(()), |v| {
        check(field, v, (0.0..=2.0).contains(&v), "in [0, 2]")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_round_trip_through_toml() {
        for name in PRESETS {
            let t = Track::preset(name).unwrap();
            t.validate().unwrap();
            let back = Track::from_toml_str(&t.to_toml()).unwrap();
            assert_eq!(back, t, "{name}");
        }
    }

    #[test]
    fn negative_stiffness_names_the_field() {
        let text = Track::paper()
            .to_toml()
            .replace("kr = 280000000.0", "kr = -3e8");
        let e = Track::from_toml_str(&text).unwrap_err();
        assert_eq!(e.field, "support.pad.kr");
        assert_eq!(e.to_string(), "support.pad.kr: must be > 0, got -3e8");
    }

    #[test]
    fn nan_and_unknown_fields_are_rejected() {
        let text = Track::paper().to_toml().replace("m = 60.0", "m = nan");
        assert_eq!(Track::from_toml_str(&text).unwrap_err().field, "rail.m");
        let text = Track::paper().to_toml().replace("m = 60.0", "mass = 60.0");
        let e = Track::from_toml_str(&text).unwrap_err();
        assert!(e.message.contains("mass"), "{e}");
    }

    #[test]
    fn toml_errors_name_the_line_and_the_key() {
        let text = Track::paper().to_toml();
        let line = text.lines().position(|l| l.starts_with("kr = ")).unwrap() + 1;
        let cases = [
            (
                "kr = 280000000.0",
                "kr = 280000000.0\nkr = 1.0",
                line + 1,
                "duplicate key",
            ),
            ("kr = 280000000.0", "kr = \"abc\"", line, "invalid type"),
            ("kr = 280000000.0", "krr = 2.0", line, "unknown field `krr`"),
        ];
        for (from, to, at, what) in cases {
            let e = Track::from_toml_str(&text.replace(from, to)).unwrap_err();
            let want = format!("line {at}, column ");
            assert!(e.message.contains(&want), "{e}");
            assert!(e.message.contains("key `support.pad.kr"), "{e}");
            assert!(e.message.contains(what), "{e}");
        }
    }

    #[test]
    fn subgrade_without_ballast_is_inconsistent() {
        let mut t = Track::paper();
        t.support.ballast = None;
        assert_eq!(t.validate().unwrap_err().field, "support.ballast");
    }

    #[test]
    fn unheld_sleeper_is_rejected() {
        let mut t = Track::paper();
        t.support.pad.k_alpha = 0.0;
        t.support.ballast.as_mut().unwrap().kl = 0.0;
        assert_eq!(t.validate().unwrap_err().field, "support");
    }

    #[test]
    fn layer_loss_factors_round_trip_and_are_checked() {
        let mut t = Track::paper();
        t.support.pad.eta = Some(0.25);
        t.support.ballast.as_mut().unwrap().eta = Some(1.0);
        let text = t.to_toml();
        assert!(
            text.contains("[support.pad]") && text.contains("eta = 0.25"),
            "{text}"
        );
        assert!(text.contains("eta = 1.0"), "{text}");
        assert_eq!(Track::from_toml_str(&text).unwrap(), t);
        assert_eq!(t.support.pad_eta(), 0.25);
        assert_eq!(t.support.ballast_eta(), 1.0);
        assert_eq!(t.support.subgrade_eta(), t.support.eta);
        // Without layer etas the TOML (and so the track hash) is as before.
        assert!(!Track::paper().to_toml().contains("eta = 0.25"));
        let bad = text.replace("eta = 1.0", "eta = -0.5");
        let e = Track::from_toml_str(&bad).unwrap_err();
        assert_eq!(e.field, "support.ballast.eta", "{e}");
    }

    #[test]
    fn hash_changes_with_parameters() {
        let mut t = Track::paper();
        let h0 = t.hash64();
        t.support.pad.kr *= 1.0 + 1e-12;
        assert_ne!(h0, t.hash64());
    }
}
