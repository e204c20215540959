//! The onboard estimator run on the host over recorded measurements: contact force, rail displacement and roughness per wheel.

use super::interact::MAX_WHEELS;
use railgreen_core::{EstimateError, Estimator, EstimatorConfig, HeapState, Kernel, Table, Wheel};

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
    let count = EstimateRunError::WheelCount {
        wheels: wheels.len(),
        loads: table.n_loads(),
    };
    if wheels.len() != table.n_loads() {
        return Err(count);
    }
    let args = (table, wheels, config, accel_m_per_s2, suspension_force_n);
    // The estimator's filter state is `[_; N]`: one instance per wheel count.
    match wheels.len() {
        1 => run_n::<1>(args),
        2 => run_n::<2>(args),
        3 => run_n::<3>(args),
        4 => run_n::<4>(args),
        5 => run_n::<5>(args),
        6 => run_n::<6>(args),
        7 => run_n::<7>(args),
        8 => run_n::<8>(args),
        _ => Err(count),
    }
}

type Args<'a, 'b> = (
    &'a Table<'b>,
    &'a [Wheel],
    EstimatorConfig,
    &'a [Vec<f64>],
    Option<&'a [Vec<f64>]>,
);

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
    (table, wheels, config, accel, forces): Args<'_, '_>,
) -> Result<EstimateRun, EstimateRunError> {
    let kernel = Kernel::new(table);
    let mut storage = HeapState::new(&kernel);
    let wheels: [Wheel; N] = std::array::from_fn(|k| wheels[k]);
    let mut e = Estimator::new(kernel, storage.view(), wheels, config, ())
        .map_err(|error| EstimateRunError::Estimate { step: 0, error })?;
    let mut run = EstimateRun::default();
    for (n, a) in accel.iter().enumerate() {
        let f = match forces {
            Some(f) => Some(row::<N>(f.get(n).map_or(&[][..], Vec::as_slice), n)?),
            None => None,
        };
        let s = e
            .step(row::<N>(a, n)?, f, ())
            .map_err(|error| EstimateRunError::Estimate { step: n + 1, error })?;
        let wide = |x: [f32; N]| x.iter().map(|&v| f64::from(v)).collect::<Vec<f64>>();
        run.contact_force_n.push(wide(s.contact_force_n));
        run.rail_m.push(wide(s.rail_m));
        run.roughness_m.push(wide(s.roughness_m));
        run.in_contact.push(s.in_contact.to_vec());
    }
    Ok(run)
}
