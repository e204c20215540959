//! The table build: memory length, phase count, Green's matrices, compaction report, table bytes.

use crate::green::FieldSolver;
use crate::green::matrix::{
    GreenMatrices, MatrixOptions, MemoryChoice, PhaseInterpolationEstimate, choose_memory,
    green_matrices_with, harmonic_difference, load_distances, load_span_m, matrix_spectrum,
    phase_interpolation_error, quantization_error, tail_beyond_memory,
};
use crate::receptance::{PeriodicTrack, SolveError};
use crate::table::cost::{self, Limits, TooLarge};
use crate::table::scenario::{Scenario, TailKind};
use crate::table::tail::{TailFitError, TailOptions, fit_tail};
use crate::table::writer::{
    Storage, TableSpec, TableWriteError, TailModes, encode_table_with_tail,
};
use crate::{ConfigError, Track};
use serde::Serialize;
use std::fmt;
use std::time::Instant;

pub use crate::table::scenario::MAX_MEMORY_S;
/// Largest phase count tried when choosing it from the accuracy target.
pub const MAX_AUTO_PHASES: usize = 256;
/// Full-rate head of a table with a modal tail, s: the broadband first
/// milliseconds of the response (a shorter head needs many more poles for
/// the same fit).
pub const HEAD_S: f64 = 0.0075;
/// Hankel window of the pole fit, s: resolves lines 1/(0.044 s) = 23 Hz
/// apart (the Doppler pairs at 20 m/s are V/d = 33 Hz apart).
pub const PENCIL_S: f64 = 0.044;

/// What a build did and what each compaction choice costs.
#[derive(Debug, Clone, Serialize)]
pub struct BuildReport {
    /// Number of loads N.
    pub n_loads: usize,
    /// Stored phases P.
    pub phases: usize,
    /// Lags computed, L (the fitted memory).
    pub lags: usize,
    /// Full-rate lags stored, H (= L without a modal tail).
    pub head_lags: usize,
    /// Modes of the recursive tail, M (0 without one).
    pub modes: usize,
    /// Memory `T = L dt`, s.
    pub memory_s: f64,
    /// Time step, s.
    pub dt_s: f64,
    /// Speed, m/s.
    pub speed_m_per_s: f64,
    /// Reference frequency of the harmonic error figures, Hz.
    pub reference_frequency_hz: f64,
    /// Truncation at `T`: relative RMS of the response tail beyond it.
    pub memory_error: f64,
    /// The response one transform period later, aliased onto the computed
    /// lags (relative RMS bound, see [`crate::green::matrix::PERIOD_MEMORIES`]).
    pub periodization_error: f64,
    /// Modal tail: fit residual over lags H..L (broadband, relative L2, worst phase and load).
    pub tail_fit_error: f64,
    /// Modal tail: the fit residual's harmonic response at the reference frequency.
    pub tail_harmonic_error: f64,
    /// Modal tail: the model's own energy beyond L (relative L2), not checked against samples.
    pub tail_beyond_memory: f64,
    /// Linear interpolation between P phases, against matrices computed at the midpoints.
    pub phase_error: PhaseInterpolationEstimate,
    /// Receiver grid (`points_per_bay`, 4-point interpolation onto the moving
    /// receivers): harmonic response at the reference frequency of the first
    /// stored phase after a sleeper (the worst) against the same phase on a
    /// grid twice as fine.
    pub grid_error: f64,
    /// 16-bit storage (relative L2), 0 for f32.
    pub quantization_error: f64,
    /// Sum of memory, periodization, tail (fit and beyond), phases, grid and storage: the
    /// estimated relative error of the kernel's output.
    pub estimated_error: f64,
    /// Storage precision.
    pub storage: Storage,
    /// Table size, bytes.
    pub bytes: usize,
    /// Wall time of the build, s.
    pub build_s: f64,
}

impl BuildReport {
    /// The warning for a table whose estimated error is above the accuracy
    /// `scenario` asked for, and why; `None` within it.
    pub fn accuracy_warning(&self, scenario: &Scenario) -> Option<String> {
        (self.estimated_error > scenario.accuracy).then(|| {
            format!(
                "the table's estimated error {:.2e} is above the accuracy asked for, {:.2e} ({}): \
                 it is stored and reported as it is",
                self.estimated_error,
                scenario.accuracy,
                match (scenario.memory_s, scenario.phases) {
                    (Some(_), _) | (_, Some(_)) =>
                        "a given --memory or --phases sets it; leave them out to choose them from --accuracy",
                    _ => "the phase count or the memory reached its cap (256 phases, 1 s)",
                }
            )
        })
    }
}

impl fmt::Display for BuildReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "N={} L={} H={} modes={} phases={} T={:.4} s bytes={} est. error={:.2e} (memory {:.1e}, periodization {:.1e}, tail fit {:.1e} / {:.1e} at {} Hz, tail beyond T {:.1e}, phases {:.1e} RMS at {} Hz / {:.1e} worst local / {:.1e} broadband, grid {:.1e}, storage {:.1e}) in {:.2} s",
            self.n_loads,
            self.lags,
            self.head_lags,
            self.modes,
            self.phases,
            self.memory_s,
            self.bytes,
            self.estimated_error,
            self.memory_error,
            self.periodization_error,
            self.tail_fit_error,
            self.tail_harmonic_error,
            self.reference_frequency_hz,
            self.tail_beyond_memory,
            self.phase_error.harmonic,
            self.reference_frequency_hz,
            self.phase_error.harmonic_worst_local,
            self.phase_error.broadband,
            self.grid_error,
            self.quantization_error,
            self.build_s
        )
    }
}

/// Why a build failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BuildError {
    /// Bad track or scenario.
    #[error("{0}")]
    Config(ConfigError),
    /// The frequency-domain solver failed.
    #[error("solver failed {0}")]
    Solve(#[from] SolveError),
    /// The table could not be encoded.
    #[error("table encoding failed: {0}")]
    Encode(TableWriteError),
    /// The modal tail could not be fitted.
    #[error("{0}")]
    Tail(TailFitError),
    /// The build would exceed its memory or time limits.
    #[error("{0}")]
    TooLarge(TooLarge),
}

/// Build the table of `scenario` on `track`; `progress(stage, done, total)` reports long stages.
pub fn build_table(
    track: &Track,
    scenario: &Scenario,
    progress: &(dyn Fn(&str, usize, usize) + Sync),
) -> Result<(Vec<u8>, BuildReport), BuildError> {
    build_table_within(track, scenario, &Limits::NONE, progress)
}

/// [`build_table`], refused with [`BuildError::TooLarge`] before each
/// expensive stage whose estimate ([`crate::table::cost`]) exceeds `limits`.
///
/// The stages: memory length ([`choose_memory`]), phase count (doubling
/// until the interpolation meets its share), the receiver-grid check, the
/// modal tail ([`fit_tail`]), then the error budget and the bytes.
pub fn build_table_within(
    track: &Track,
    scenario: &Scenario,
    limits: &Limits,
    progress: &(dyn Fn(&str, usize, usize) + Sync),
) -> Result<(Vec<u8>, BuildReport), BuildError> {
    let start = Instant::now();
    let Front {
        plan,
        memory,
        lags,
        spectrum,
        points_per_bay,
        p,
        phase_error,
        table,
        tail_options,
    } = Front::run(track, scenario, limits, progress)?;
    let fine = FieldSolver::new(&plan.periodic, &spectrum, 2 * points_per_bay)?;
    let grid_error = plan.receiver_grid_error(&fine, &table, lags, progress)?;
    // A tail shorter than the head is not worth a model.
    let modal = scenario.tail == TailKind::Modal && lags > 2 * tail_options.head_lags;
    let (stored, tail, tail_fit) = if modal {
        progress("modal tail", 0, 1);
        let fit = fit_tail(&table, &tail_options, plan.tail_target(), plan.reference_hz)
            .map_err(BuildError::Tail)?;
        progress("modal tail", 1, 1);
        let errors = (fit.fit_error, fit.harmonic_error, fit.beyond_memory);
        (head_of(&table, tail_options.head_lags), fit.modes, errors)
    } else {
        (table, TailModes::default(), (0.0, 0.0, 0.0))
    };
    let storage = scenario.storage;
    let q_err = match storage {
        Storage::F32 => 0.0,
        Storage::I16 => quantization_error(&stored),
    };
    let memory_error = memory.tail_error;
    let periodization_error = memory.periodization_error;
    let estimated_error = memory_error
        + periodization_error
        + tail_fit.0
        + tail_fit.2
        + phase_error.harmonic
        + grid_error
        + q_err;
    let spec = TableSpec {
        n_loads: scenario.load_positions_m.len(),
        n_phases: p,
        n_lags: stored.lags,
        memory_lags: lags,
        dt_s: plan.dt_s,
        speed_m_per_s: scenario.speed_m_per_s,
        sleeper_bay_m: plan.bay_m,
        load_positions_m: scenario.load_positions_m.clone(),
        track_hash: track.hash64(),
        scenario_hash: crate::model::track::hash_text(&scenario.to_toml()),
        estimated_error,
        storage,
    };
    let bytes = encode_table_with_tail(&spec, &stored.flat(), &tail).map_err(BuildError::Encode)?;
    let report = BuildReport {
        n_loads: spec.n_loads,
        phases: p,
        lags,
        head_lags: stored.lags,
        modes: tail.poles.len(),
        memory_s: lags as f64 * plan.dt_s,
        dt_s: plan.dt_s,
        speed_m_per_s: scenario.speed_m_per_s,
        reference_frequency_hz: plan.reference_hz,
        memory_error,
        periodization_error,
        tail_fit_error: tail_fit.0,
        tail_harmonic_error: tail_fit.1,
        tail_beyond_memory: tail_fit.2,
        phase_error,
        grid_error,
        quantization_error: q_err,
        estimated_error,
        storage: scenario.storage,
        bytes: bytes.len(),
        build_s: start.elapsed().as_secs_f64(),
    };
    Ok((bytes, report))
}

/// The stored phases' Green's matrices over a build's whole memory (what
/// its modal tail is fitted to), with how the build would fit it.
#[derive(Debug, Clone)]
pub struct StoredMatrices {
    /// The matrices at the P stored phases, every lag of the memory.
    pub matrices: GreenMatrices,
    /// The build's tail options (head lags, Hankel window).
    pub tail_options: TailOptions,
    /// The tail fit's share of the accuracy target (relative L2).
    pub tail_target: f64,
    /// Where the harmonic errors are taken, Hz.
    pub reference_hz: f64,
}

/// The first stages of [`build_table`] (memory, phase count, the stored
/// phases' matrices), stopped before the tail fit: for tails fitted across
/// the tables of a set.
pub fn stored_matrices(
    track: &Track,
    scenario: &Scenario,
    progress: &(dyn Fn(&str, usize, usize) + Sync),
) -> Result<StoredMatrices, BuildError> {
    let front = Front::run(track, scenario, &Limits::NONE, progress)?;
    Ok(StoredMatrices {
        tail_target: front.plan.tail_target(),
        reference_hz: front.plan.reference_hz,
        matrices: front.table,
        tail_options: front.tail_options,
    })
}

/// What every build computes before its receiver-grid check and its tail.
struct Front<'a> {
    plan: Plan<'a>,
    memory: MemoryChoice,
    lags: usize,
    /// Bloch waves of every bin, shared by all the phase levels tried.
    spectrum: crate::green::Spectrum,
    points_per_bay: usize,
    p: usize,
    phase_error: PhaseInterpolationEstimate,
    /// The matrices at the P stored phases.
    table: GreenMatrices,
    tail_options: TailOptions,
}

impl<'a> Front<'a> {
    fn run(
        track: &Track,
        scenario: &'a Scenario,
        limits: &Limits,
        progress: &(dyn Fn(&str, usize, usize) + Sync),
    ) -> Result<Self, BuildError> {
        let plan = Plan::new(track, scenario)?;
        let memory = plan.memory(limits, progress)?;
        let lags = plan.lags_within(memory.memory_s, limits)?;
        let opts = MatrixOptions {
            points_per_bay: scenario.points_per_bay,
            ..MatrixOptions::default()
        };
        let spectrum = matrix_spectrum(plan.dt_s, lags, opts.oversampling);
        let mut phases = PhaseLevels {
            solver: FieldSolver::new(&plan.periodic, &spectrum, opts.points_per_bay)?,
            computed: Default::default(),
        };
        let (p, exact, phase_error) = plan.phases(&mut phases, lags, progress)?;
        let mut table = exact;
        table.phases = table.phases.into_iter().step_by(2).collect();
        let tail_options = TailOptions {
            head_lags: ((HEAD_S / plan.dt_s).round() as usize).max(2),
            pencil: ((PENCIL_S / plan.dt_s).round() as usize).clamp(64, 1500),
            ..TailOptions::default()
        };
        Ok(Front {
            plan,
            memory,
            lags,
            spectrum,
            points_per_bay: opts.points_per_bay,
            p,
            phase_error,
            table,
            tail_options,
        })
    }
}

/// What the build derives from a validated track and scenario before any solve.
struct Plan<'a> {
    scenario: &'a Scenario,
    periodic: PeriodicTrack,
    bay_m: f64,
    dt_s: f64,
    /// Where the harmonic error figures are taken, Hz.
    reference_hz: f64,
    /// Half the accuracy target: the phase interpolation's share; the
    /// memory has the other half (with a modal tail: a quarter for the
    /// truncation of the fitted samples, a quarter for the fit).
    budget: f64,
}

impl<'a> Plan<'a> {
    fn new(track: &Track, scenario: &'a Scenario) -> Result<Self, BuildError> {
        track.validate().map_err(BuildError::Config)?;
        let bay_m = track.support.d;
        scenario.validate(bay_m).map_err(BuildError::Config)?;
        let dt_s = scenario.dt_s().map_err(BuildError::Config)?;
        let reference_hz = scenario.frequency_hz.unwrap_or_else(|| {
            crate::model::beam::Beam::new(&track.rail).pinned_pinned_span_hz(bay_m)
        });
        Ok(Plan {
            scenario,
            periodic: PeriodicTrack::new(track),
            bay_m,
            dt_s,
            reference_hz,
            budget: 0.5 * scenario.accuracy,
        })
    }

    /// The modal tail's share of the accuracy target: half the memory's half.
    fn tail_target(&self) -> f64 {
        0.5 * self.budget
    }

    /// The memory: as given (still reporting what it cuts off) or the
    /// shortest that meets the memory's share of the budget.
    fn memory(
        &self,
        limits: &Limits,
        progress: &(dyn Fn(&str, usize, usize) + Sync),
    ) -> Result<MemoryChoice, BuildError> {
        let s = self.scenario;
        let share = if s.tail == TailKind::Modal {
            0.5 * self.budget
        } else {
            self.budget
        };
        let distances = load_distances(&s.load_positions_m);
        let observe_s = MAX_MEMORY_S.max(2.0 * s.memory_s.unwrap_or(0.0));
        let probes = cost::memory_probes(observe_s, self.dt_s, 2.0 * distances.len() as f64);
        limits
            .check(
                "the memory probes of this table",
                probes,
                "shorten --memory",
            )
            .map_err(BuildError::TooLarge)?;
        progress("memory", 0, 1);
        let (track, dt) = (&self.periodic, self.dt_s);
        let memory = match s.memory_s {
            Some(t) => tail_beyond_memory(track, &distances, dt, t, MAX_MEMORY_S)?,
            None => choose_memory(track, &distances, dt, share, MAX_MEMORY_S)?,
        };
        progress("memory", 1, 1);
        Ok(memory)
    }

    /// The lag count of `memory_s`, refused if its Green's matrices exceed `limits`.
    fn lags_within(&self, memory_s: f64, limits: &Limits) -> Result<usize, BuildError> {
        let s = self.scenario;
        let (dt, lags_f) = (self.dt_s, (memory_s / self.dt_s).ceil().max(2.0));
        // The phase count: as given, else a typical automatic choice.
        let phases_estimate = s.phases.unwrap_or(32) as f64;
        let matrices = cost::green_matrices(
            s.load_positions_m.len(),
            load_span_m(&s.load_positions_m),
            s.speed_m_per_s,
            dt,
            lags_f,
            phases_estimate,
            self.bay_m,
            s.points_per_bay,
        );
        limits
            .check(
                &format!(
                    "the Green's matrices of this table ({lags_f:.0} lags of {dt:.3e} s, {phases_estimate} phases)"
                ),
                matrices,
                "shorten --memory, raise --dt (or lower --frequency / --samples-per-period), or give fewer --phases",
            )
            .map_err(BuildError::TooLarge)?;
        Ok(lags_f as usize)
    }

    /// The phase count P (as given, else doubled from 4 until the
    /// interpolation meets its share) with the matrices at 2P phases (the
    /// even ones are the table, the odd ones measure the interpolation).
    fn phases(
        &self,
        levels: &mut PhaseLevels,
        lags: usize,
        progress: &(dyn Fn(&str, usize, usize) + Sync),
    ) -> Result<(usize, GreenMatrices, PhaseInterpolationEstimate), SolveError> {
        let f_ref = self.reference_hz;
        let mut level = |p: usize| -> Result<_, SolveError> {
            let m = levels.matrices(self, 2 * p, lags, progress)?;
            let e = phase_interpolation_error(&m, f_ref);
            Ok((p, m, e))
        };
        match self.scenario.phases {
            Some(p) => level(p),
            None => {
                let mut p = 4;
                loop {
                    let (p_done, m, e) = level(p)?;
                    if e.harmonic <= self.budget || p >= MAX_AUTO_PHASES {
                        break Ok((p_done, m, e));
                    }
                    p *= 2;
                }
            }
        }
    }

    /// The receiver grid's share: the first stored phase after a sleeper
    /// (where the sleeper and the source are closest, the interpolation
    /// stencils shortest and the grid error largest) again on a grid twice
    /// as fine. Away from the point forces 4-point interpolation is fourth
    /// order, so the difference is the coarse grid's error.
    fn receiver_grid_error(
        &self,
        fine: &FieldSolver,
        table: &GreenMatrices,
        lags: usize,
        progress: &(dyn Fn(&str, usize, usize) + Sync),
    ) -> Result<f64, SolveError> {
        let checked_phase = usize::from(table.phases.len() > 1);
        let s = self.scenario;
        let fine = green_matrices_with(
            fine,
            &s.load_positions_m,
            s.speed_m_per_s,
            lags,
            &[table.phases[checked_phase].0],
            &|a, b| progress("receiver grid check", a, b),
        )?;
        Ok(harmonic_difference(
            table,
            checked_phase,
            &fine,
            0,
            self.reference_hz,
        ))
    }
}

/// Green's matrices of the phase levels tried, each phase solved once:
/// keyed by the phase as a reduced fraction `(j, n)` of the bay (`j/n·d`),
/// so a level of 2P phases reuses every phase of the level P before it.
struct PhaseLevels {
    solver: FieldSolver,
    computed: std::collections::BTreeMap<(usize, usize), Vec<f64>>,
}

impl PhaseLevels {
    /// The matrices at the `n` phases `j/n·d`, `j = 0..n`.
    fn matrices(
        &mut self,
        plan: &Plan,
        n: usize,
        lags: usize,
        progress: &(dyn Fn(&str, usize, usize) + Sync),
    ) -> Result<GreenMatrices, SolveError> {
        let key = |j: usize| {
            let g = gcd(j, n);
            (j / g, n / g)
        };
        let phase_m = |j: usize| j as f64 * plan.bay_m / n as f64;
        let missing: Vec<usize> = (0..n)
            .filter(|&j| !self.computed.contains_key(&key(j)))
            .collect();
        let phases_m: Vec<f64> = missing.iter().map(|&j| phase_m(j)).collect();
        let stage = format!("green's matrices, {} phases", n / 2);
        let s = plan.scenario;
        let mut m = green_matrices_with(
            &self.solver,
            &s.load_positions_m,
            s.speed_m_per_s,
            lags,
            &phases_m,
            &|a, b| progress(&stage, a, b),
        )?;
        for (&j, (_, w)) in missing.iter().zip(std::mem::take(&mut m.phases)) {
            self.computed.insert(key(j), w);
        }
        m.phases = (0..n)
            .map(|j| {
                let w = self.computed.get(&key(j)).ok_or_else(|| {
                    SolveError::internal(&format!("internal: phase {j}/{n} was not computed"))
                })?;
                Ok((phase_m(j), w.clone()))
            })
            .collect::<Result<_, SolveError>>()?;
        Ok(m)
    }
}

/// Greatest common divisor (`gcd(0, n) = n`).
fn gcd(a: usize, b: usize) -> usize {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// The first `head` lags of every row.
fn head_of(m: &GreenMatrices, head: usize) -> GreenMatrices {
    let phases = m
        .phases
        .iter()
        .map(|(phi, w)| {
            let rows = w.chunks(m.lags).flat_map(|r| r[..head].iter().copied());
            (*phi, rows.collect())
        })
        .collect();
    GreenMatrices {
        positions_m: m.positions_m.clone(),
        speed_m_per_s: m.speed_m_per_s,
        dt_s: m.dt_s,
        bay_m: m.bay_m,
        lags: head,
        phases,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small(phases: usize) -> Scenario {
        let mut s = Scenario::paper(40.0);
        s.samples_per_period = Some(16.0);
        s.memory_s = Some(0.01);
        s.phases = Some(phases);
        s
    }

    #[test]
    fn table_reads_back_and_phase_error_shrinks_with_phases() {
        let t = Track::paper();
        let (bytes4, r4) = build_table(&t, &small(8), &|_, _, _| {}).unwrap();
        let (_, r8) = build_table(&t, &small(16), &|_, _, _| {}).unwrap();
        let aligned = crate::run::simulate::AlignedBytes::new(&bytes4);
        let table = aligned.table().unwrap();
        assert_eq!(table.n_loads(), 2);
        assert_eq!(table.n_phases(), 8);
        assert_eq!(table.n_lags(), r4.lags);
        assert_eq!(table.header().track_hash, t.hash64());
        // Linear interpolation tends to order 2 (ratio 4) once the phase spacing resolves
        // the rows' short-wavelength content; at 8 -> 16 phases the ratio is about 2.7.
        let ratio = r4.phase_error.broadband / r8.phase_error.broadband;
        eprintln!(
            "phase error P=8 {:?}, P=16 {:?}, ratio {ratio}",
            r4.phase_error, r8.phase_error
        );
        assert!((2.3..6.0).contains(&ratio), "{ratio}");
    }
}
