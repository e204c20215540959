//! The onboard estimator run on the host over recorded measurements: contact force, rail displacement and roughness per wheel.

use super::interact::MAX_WHEELS;
use super::speed::{SpeedOptions, SpeedProfile};
use railgreen_core::{
    Convolution, EstimateError, Estimator, EstimatorConfig, HeapSpeedState, HeapState, Kernel,
    KernelError, Table, TableSet, Wheel,
};

/// Why an estimator run failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EstimateRunError {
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
    /// A measurement row has another number of values than wheels.
    #[error("measurement row {row} has {got} value(s) for {wheels} wheel(s)")]
    RowLength {
        /// Row (0-based step).
        row: usize,
        /// Values in it.
        got: usize,
        /// Wheels.
        wheels: usize,
    },
    /// The table set's speed schedule refused the run's options.
    #[error("table set: {0}")]
    Schedule(KernelError),
    /// The estimator refused its settings or a measurement.
    #[error("at step {step}: {error}")]
    Estimate {
        /// Step (0: construction).
        step: usize,
        /// What the estimator said.
        error: EstimateError,
    },
}

/// Estimates per step `[n][k]` (all positive downward).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EstimateRun {
    /// Contact force, N.
    pub contact_force_n: Vec<Vec<f64>>,
    /// Rail displacement under the wheel, m.
    pub rail_m: Vec<Vec<f64>>,
    /// Roughness (high-passed), m.
    pub roughness_m: Vec<Vec<f64>>,
    /// Whether the wheel is estimated in contact.
    pub in_contact: Vec<Vec<bool>>,
    /// The first row whose estimates are valid: the start-up is over from
    /// there on ([`Estimator::settling_steps`]; row n is step n + 1).
    pub settled_from_row: usize,
}

/// Runs the estimator of `wheels` on `table` over `accel_m_per_s2[n][k]` (step n at
/// `t_n = n·dt`: wheel k at `a_k + V·t_n`, the table's phase; n = 0 is the static start) and,
/// if measured, `suspension_force_n[n][k]`.
pub fn run_estimator(
    table: &Table<'_>,
    wheels: &[Wheel],
    config: EstimatorConfig,
    accel_m_per_s2: &[Vec<f64>],
    suspension_force_n: Option<&[Vec<f64>]>,
) -> Result<EstimateRun, EstimateRunError> {
    let source = Source::Table(table);
    by_wheel_count(
        &source,
        wheels,
        config,
        (accel_m_per_s2, suspension_force_n),
    )
}

/// [`run_estimator`] on a table set along a speed profile: step n moves the
/// train by the profile's distance from `t_n` to `t_{n+1}`, and the rail
/// terms come from the set's tables around the current speed as `options`
/// say. Starts in static equilibrium at the speed of the first tick.
pub fn run_estimator_along(
    set: &TableSet<'_>,
    wheels: &[Wheel],
    config: EstimatorConfig,
    (profile, options): (&SpeedProfile, &SpeedOptions),
    accel_m_per_s2: &[Vec<f64>],
    suspension_force_n: Option<&[Vec<f64>]>,
) -> Result<EstimateRun, EstimateRunError> {
    let source = Source::Set(set, profile, options);
    by_wheel_count(
        &source,
        wheels,
        config,
        (accel_m_per_s2, suspension_force_n),
    )
}

/// What an estimator run convolves: one table, or a set along a profile.
enum Source<'a, 'b> {
    Table(&'a Table<'b>),
    Set(&'a TableSet<'b>, &'a SpeedProfile, &'a SpeedOptions),
}

/// The measurements of a run: accelerations `[n][k]`, suspension forces if measured.
type Measured<'a> = (&'a [Vec<f64>], Option<&'a [Vec<f64>]>);

fn by_wheel_count(
    source: &Source<'_, '_>,
    wheels: &[Wheel],
    config: EstimatorConfig,
    measured: Measured<'_>,
) -> Result<EstimateRun, EstimateRunError> {
    let loads = match source {
        Source::Table(t) => t.n_loads(),
        Source::Set(s, ..) => s.n_loads(),
    };
    let count = EstimateRunError::WheelCount {
        wheels: wheels.len(),
        loads,
    };
    if wheels.len() != loads {
        return Err(count);
    }
    // The estimator's filter state is `[_; N]`: one instance per wheel count.
    match wheels.len() {
        1 => run_n::<1>(source, wheels, config, measured),
        2 => run_n::<2>(source, wheels, config, measured),
        3 => run_n::<3>(source, wheels, config, measured),
        4 => run_n::<4>(source, wheels, config, measured),
        5 => run_n::<5>(source, wheels, config, measured),
        6 => run_n::<6>(source, wheels, config, measured),
        7 => run_n::<7>(source, wheels, config, measured),
        8 => run_n::<8>(source, wheels, config, measured),
        _ => Err(count),
    }
}

fn row<const N: usize>(values: &[f64], row: usize) -> Result<[f32; N], EstimateRunError> {
    if values.len() != N {
        return Err(EstimateRunError::RowLength {
            row,
            got: values.len(),
            wheels: N,
        });
    }
    Ok(std::array::from_fn(|k| values[k] as f32))
}

fn run_n<const N: usize>(
    source: &Source<'_, '_>,
    wheels: &[Wheel],
    config: EstimatorConfig,
    measured: Measured<'_>,
) -> Result<EstimateRun, EstimateRunError> {
    let wheels: [Wheel; N] = std::array::from_fn(|k| wheels[k]);
    let start = |error| EstimateRunError::Estimate { step: 0, error };
    match source {
        Source::Table(table) => {
            let kernel = Kernel::new(table);
            let mut storage = HeapState::new(&kernel);
            let e = Estimator::new(kernel, storage.view(), wheels, config, ()).map_err(start)?;
            drive(e, &|_| (), measured)
        }
        Source::Set(set, profile, options) => {
            let kernels: Vec<Kernel<'_>> =
                (0..set.n_speeds()).filter_map(|s| set.kernel(s)).collect();
            let schedule = options
                .schedule(&kernels)
                .map_err(EstimateRunError::Schedule)?;
            let mut storage = HeapSpeedState::new(&schedule);
            let dt = set.dt_s();
            let s = |n: usize| profile.distance_m(n as f64 * dt);
            // the tick from t_n to t_{n+1}: step n moves the train on by it
            let travelled = |n: usize| (s(n + 1) - s(n)) as f32;
            let e = Estimator::new(schedule, storage.view(), wheels, config, travelled(0))
                .map_err(start)?;
            drive(e, &travelled, measured)
        }
    }
}

/// Every measured step of an estimator, step n moving by `motion(n)`.
fn drive<C: Convolution, const N: usize>(
    mut e: Estimator<'_, C, N>,
    motion: &dyn Fn(usize) -> C::Motion,
    (accel, forces): Measured<'_>,
) -> Result<EstimateRun, EstimateRunError> {
    let mut run = EstimateRun {
        settled_from_row: (e.settling_steps() as usize).saturating_sub(1),
        ..EstimateRun::default()
    };
    for (n, a) in accel.iter().enumerate() {
        let f = match forces {
            Some(f) => Some(row::<N>(f.get(n).map_or(&[][..], Vec::as_slice), n)?),
            None => None,
        };
        let s = e
            .step(row::<N>(a, n)?, f, motion(n))
            .map_err(|error| EstimateRunError::Estimate { step: n + 1, error })?;
        let wide = |x: [f32; N]| x.iter().map(|&v| f64::from(v)).collect::<Vec<f64>>();
        run.contact_force_n.push(wide(s.contact_force_n));
        run.rail_m.push(wide(s.rail_m));
        run.roughness_m.push(wide(s.roughness_m));
        run.in_contact.push(s.in_contact.to_vec());
    }
    Ok(run)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::run::simulate::AlignedBytes;
    use railgreen_core::SpeedBlend;

    /// On a table set at the constant speed of one of its tables, the
    /// estimator runs through the same code as on that table alone, and
    /// gives its estimates (to the rounding of odometry's phase).
    #[test]
    fn along_a_constant_speed_it_is_the_tables_estimator() {
        let bytes = include_bytes!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../core/tests/data/speeds_f32.rgs"
        ));
        let aligned = AlignedBytes::new(bytes);
        let set = TableSet::from_bytes(aligned.bytes()).unwrap();
        let table = set.table(0).unwrap();
        let wheel = Wheel {
            unsprung_mass_kg: 600.0,
            static_load_n: 75e3,
            hertz_n_per_m1_5: 9.4e10,
        };
        let config = EstimatorConfig::for_speed(table.speed_m_per_s() as f32, 1.0);
        let accel: Vec<Vec<f64>> = (0..400)
            .map(|n| vec![0.3 + 2.0 * (n as f64 * 0.05).sin()])
            .collect();
        let alone = run_estimator(&table, &[wheel], config, &accel, None).unwrap();
        let profile = SpeedProfile::Points(vec![(0.0, table.speed_m_per_s())]);
        let options = SpeedOptions::new(SpeedBlend::Nearest);
        let along = run_estimator_along(&set, &[wheel], config, (&profile, &options), &accel, None)
            .unwrap();
        assert_eq!(along.in_contact, alone.in_contact);
        // the rail displacement (and the roughness from it) is the kernel's part
        for (x, y) in [
            (&along.rail_m, &alone.rail_m),
            (&along.roughness_m, &alone.roughness_m),
        ] {
            let scale = y.iter().map(|r| r[0].abs()).fold(0.0, f64::max);
            assert!(scale > 0.0);
            for (a, b) in x.iter().zip(y) {
                assert!((a[0] - b[0]).abs() <= 1e-5 * scale, "{a:?} vs {b:?}");
            }
        }
        // a ramp within the set runs too, each step from the tables around its speed
        let ramp = SpeedProfile::Ramp {
            from: 10.0,
            to: 20.0,
            accel: 200.0,
        };
        let interpolated = SpeedOptions::new(SpeedBlend::Interpolated);
        let ramped =
            run_estimator_along(&set, &[wheel], config, (&ramp, &interpolated), &accel, None)
                .unwrap();
        assert!(ramped.rail_m.iter().all(|r| r[0].is_finite()));
        assert_ne!(ramped.rail_m, alone.rail_m);
    }
}
