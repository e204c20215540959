//! The wheel–rail coupled run on a table: wheels on Hertz springs riding the kernel over a roughness.

use railgreen_core::{
    ContactError, Convolution, Coupling, HeapSpeedState, HeapState, Kernel, Table, TableSet, Wheel,
};

use super::speed::{SpeedOptions, SpeedProfile};

/// Most wheels a coupled run takes (the Newton system is fixed-size per N).
pub const MAX_WHEELS: usize = 8;

/// Why a coupled run failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InteractError {
    /// The number of wheels differs from the table's loads, or exceeds [`MAX_WHEELS`].
    #[error(
        "{wheels} wheel(s) for a table of {loads} load(s): give one wheel per load (at most {MAX_WHEELS})"
    )]
    WheelCount {
        /// Wheels given.
        wheels: usize,
        /// Loads of the table.
        loads: usize,
    },
    /// The coupling refused a wheel, the roughness or a step.
    #[error("at step {step}: {error}")]
    Contact {
        /// Step (0: setting up the static equilibrium).
        step: usize,
        /// What the coupling said.
        error: ContactError,
    },
}

/// One wheel at one step of a coupled run (all positive downward).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelSample {
    /// Track position of the wheel, m.
    pub position_m: f64,
    /// Roughness under it, m (positive = dip).
    pub roughness_m: f64,
    /// Contact force, N (≥ 0).
    pub contact_force_n: f64,
    /// Wheel displacement, m.
    pub wheel_displacement_m: f64,
    /// Wheel acceleration, m/s².
    pub wheel_acceleration_m_per_s2: f64,
    /// Rail displacement under the wheel, m.
    pub rail_displacement_m: f64,
    /// Whether the wheel touches the rail (contact force > 0).
    pub in_contact: bool,
}

/// A coupled run: `samples[n][k]` for wheel k at `t_n = n·dt`, n = 0 the static equilibrium.
#[derive(Debug, Clone, PartialEq)]
pub struct CoupledRun {
    /// Time step, s.
    pub dt_s: f64,
    /// The samples, one row per step.
    pub samples: Vec<Vec<WheelSample>>,
    /// Steps whose Newton iteration stopped at its bound before reaching round-off.
    pub unconverged_steps: usize,
    /// Most Newton iterations a step took.
    pub max_iterations: u8,
}

impl CoupledRun {
    /// Intervals of lost contact per wheel: `(first step, last step)` of each.
    pub fn losses_of_contact(&self) -> Vec<Vec<(usize, usize)>> {
        let n_wheels = self.samples.first().map_or(0, Vec::len);
        (0..n_wheels)
            .map(|k| {
                let mut out: Vec<(usize, usize)> = Vec::new();
                for (n, row) in self.samples.iter().enumerate() {
                    if row[k].in_contact {
                        continue;
                    }
                    match out.last_mut() {
                        Some(last) if last.1 + 1 == n => last.1 = n,
                        _ => out.push((n, n)),
                    }
                }
                out
            })
            .collect()
    }
}

/// Readies `roughness` for a coupled run of `steps` steps on `table`: checks
/// that it covers every wheel's travel (from the first load's position to
/// the last one's plus V·(steps − 1)·dt) and drops the bands of a random
/// profile shorter than 4 steps of travel (not resolved by the time step);
/// what was dropped, as notes for the user.
pub fn prepare_roughness(
    roughness: &mut crate::model::roughness::Roughness,
    table: &Table<'_>,
    steps: usize,
) -> Result<Vec<String>, crate::model::track::ConfigError> {
    let (dt, v) = (table.dt_s(), table.speed_m_per_s());
    let positions: Vec<f64> = table.load_positions_m().collect();
    let travel_m = v * steps.saturating_sub(1) as f64 * dt;
    prepare_roughness_for(roughness, &positions, travel_m, v * dt)
}

/// [`prepare_roughness`] for wheels at `positions_m` that travel `travel_m`
/// (m) in all and at most `step_m` (m) per step.
pub fn prepare_roughness_for(
    roughness: &mut crate::model::roughness::Roughness,
    positions_m: &[f64],
    travel_m: f64,
    step_m: f64,
) -> Result<Vec<String>, crate::model::track::ConfigError> {
    let from = positions_m.iter().fold(f64::INFINITY, |m, x| m.min(*x));
    let to = positions_m.iter().fold(f64::NEG_INFINITY, |m, x| m.max(*x)) + travel_m;
    roughness.covers(from, to)?;
    let mut notes = Vec::new();
    if let crate::model::roughness::Roughness::Random(p) = roughness {
        let shortest = 4.0 * step_m;
        let dropped = p.keep_longer_than(shortest);
        if let Some(first) = dropped.first() {
            notes.push(format!(
                "random roughness: {} band(s) from {:.3} cm down left out, shorter than 4 steps \
                 of travel ({:.3} cm)",
                dropped.len(),
                first.0 * 100.0,
                shortest * 100.0
            ));
        }
    }
    Ok(notes)
}

/// `$run::<N>($args)` for the wheel count `$n` (the Newton system is an
/// `SMatrix<N, N>`: one instance per count), or `$none` beyond [`MAX_WHEELS`].
macro_rules! by_wheel_count {
    ($n:expr, $none:expr, $run:ident($($arg:expr),*)) => {
        match $n {
            1 => $run::<1>($($arg),*),
            2 => $run::<2>($($arg),*),
            3 => $run::<3>($($arg),*),
            4 => $run::<4>($($arg),*),
            5 => $run::<5>($($arg),*),
            6 => $run::<6>($($arg),*),
            7 => $run::<7>($($arg),*),
            8 => $run::<8>($($arg),*),
            _ => Err($none),
        }
    };
}

/// Runs `wheels` (one per table load, in its order) over `roughness(x)` (m at
/// track position x m) for `steps` steps after the static start, on the
/// table's kernel: wheel k at `a_k + V·t_n`.
pub fn run_coupled(
    table: &Table<'_>,
    wheels: &[Wheel],
    roughness: &dyn Fn(f64) -> f64,
    steps: usize,
) -> Result<CoupledRun, InteractError> {
    let count = counted(wheels, table.n_loads())?;
    by_wheel_count!(wheels.len(), count, run_n(table, wheels, roughness, steps))
}

/// [`run_coupled`] on a table set along a speed profile: wheel k at
/// `a_k + s(t_n)` with `s` the profile's travelled distance, the kernel
/// given the distance of every tick (`s(t_{n+1}) − s(t_n)`) and its output
/// taken from the set's tables around the current speed as `options` say
/// ([`Coupling`] on a `SpeedKernel`). Starts in static equilibrium at the speed of the
/// first tick.
pub fn run_coupled_along(
    set: &TableSet<'_>,
    wheels: &[Wheel],
    roughness: &dyn Fn(f64) -> f64,
    profile: &SpeedProfile,
    options: &SpeedOptions,
    steps: usize,
) -> Result<CoupledRun, InteractError> {
    let count = counted(wheels, set.n_loads())?;
    by_wheel_count!(
        wheels.len(),
        count,
        run_along_n(set, wheels, roughness, profile, options, steps)
    )
}

/// The error for the wheel count beyond [`MAX_WHEELS`] if `wheels` fit the `loads`; else that error.
fn counted(wheels: &[Wheel], loads: usize) -> Result<InteractError, InteractError> {
    let count = InteractError::WheelCount {
        wheels: wheels.len(),
        loads,
    };
    if wheels.len() == loads {
        Ok(count)
    } else {
        Err(count)
    }
}

fn run_along_n<const N: usize>(
    set: &TableSet<'_>,
    wheels: &[Wheel],
    roughness: &dyn Fn(f64) -> f64,
    profile: &SpeedProfile,
    options: &SpeedOptions,
    steps: usize,
) -> Result<CoupledRun, InteractError> {
    let fail = |step: usize| move |error| InteractError::Contact { step, error };
    let kernels: Vec<Kernel<'_>> = (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
    let schedule = options
        .schedule(&kernels)
        .map_err(|e| fail(0)(ContactError::Kernel(e)))?;
    let mut storage = HeapSpeedState::new(&schedule);
    let wheels: [Wheel; N] = std::array::from_fn(|k| wheels[k]);
    let dt = set.dt_s();
    let a: Vec<f64> = set
        .table(0)
        .map(|t| t.load_positions_m().collect())
        .unwrap_or_default();
    let s = |n: usize| profile.distance_m(n as f64 * dt);
    // the tick from t_n to t_{n+1}: the step at t_n moves the train on by it
    let travelled = |n: usize| (s(n + 1) - s(n)) as f32;
    let at = |n: usize| -> [f64; N] { std::array::from_fn(|k| a[k] + s(n)) };
    let r0 = at(0).map(|x| roughness(x) as f32);
    let coupling =
        Coupling::new(schedule, storage.view(), wheels, r0, travelled(0)).map_err(fail(0))?;
    run_drive(coupling, &travelled, dt, &at, roughness, steps)
}

fn run_n<const N: usize>(
    table: &Table<'_>,
    wheels: &[Wheel],
    roughness: &dyn Fn(f64) -> f64,
    steps: usize,
) -> Result<CoupledRun, InteractError> {
    let kernel = Kernel::new(table);
    let mut storage = HeapState::new(&kernel);
    let wheels: [Wheel; N] = std::array::from_fn(|k| wheels[k]);
    let (dt, v) = (table.dt_s(), table.speed_m_per_s());
    let a: Vec<f64> = table.load_positions_m().collect();
    let at = |n: usize| -> [f64; N] { std::array::from_fn(|k| a[k] + v * n as f64 * dt) };
    let r0 = at(0).map(|x| roughness(x) as f32);
    let c = Coupling::new(kernel, storage.view(), wheels, r0, ())
        .map_err(|error| InteractError::Contact { step: 0, error })?;
    run_drive(c, &|_| (), dt, &at, roughness, steps)
}

/// Steps 1..=steps of a coupling with the wheels at `at(n)` (m) over
/// `roughness(x)`, step n moving by `motion(n)`; the samples from the
/// static start on.
fn run_drive<C: Convolution, const N: usize>(
    mut c: Coupling<'_, C, N>,
    motion: &dyn Fn(usize) -> C::Motion,
    dt: f64,
    at: &dyn Fn(usize) -> [f64; N],
    roughness: &dyn Fn(f64) -> f64,
    steps: usize,
) -> Result<CoupledRun, InteractError> {
    let under = |x: &[f64; N]| -> [f32; N] { x.map(|x| roughness(x) as f32) };
    let fail = |step: usize| move |error| InteractError::Contact { step, error };
    let sample = |x: f64, r: f32, p: f32, z: f32, acc: f32, w: f32| WheelSample {
        position_m: x,
        roughness_m: f64::from(r),
        contact_force_n: f64::from(p),
        wheel_displacement_m: f64::from(z),
        wheel_acceleration_m_per_s2: f64::from(acc),
        rail_displacement_m: f64::from(w),
        in_contact: p > 0.0,
    };
    let x0 = at(0);
    let r0 = under(&x0);
    let mut run = CoupledRun {
        dt_s: dt,
        samples: Vec::with_capacity(steps + 1),
        unconverged_steps: 0,
        max_iterations: 0,
    };
    let (p0, z0, w0) = (
        c.forces_n(),
        c.wheel_displacement_m(),
        c.rail_displacement_m(),
    );
    run.samples.push(
        (0..N)
            .map(|k| sample(x0[k], r0[k], p0[k], z0[k], 0.0, w0[k]))
            .collect(),
    );
    for n in 1..=steps {
        let x = at(n);
        let r = under(&x);
        let s = c.step(r, motion(n)).map_err(fail(n))?;
        run.unconverged_steps += usize::from(!s.converged);
        run.max_iterations = run.max_iterations.max(s.iterations);
        run.samples.push(
            (0..N)
                .map(|k| {
                    sample(
                        x[k],
                        r[k],
                        s.force_n[k],
                        s.wheel_m[k],
                        s.wheel_acceleration_m_per_s2[k],
                        s.rail_m[k],
                    )
                })
                .collect(),
        );
    }
    Ok(run)
}
