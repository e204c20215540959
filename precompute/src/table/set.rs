//! Speed-scheduled table sets: one scenario's tables at several speeds in one file, and how far apart the speeds may be.
//!
//! The layout is `docs/TABLE_FORMAT.md`, section "Table sets"; the reader
//! is `railgreen_core::TableSet`. [`speed_errors`] says what using a table
//! at a speed between its neighbours' costs: for each pair of neighbouring
//! tables, the relative difference of their responses (harmonic at the
//! reference frequency and static), and from it the error of the kernel's
//! nearest-speed and linear-in-speed outputs midway between them;
//! [`speed_errors_over`] the same for broadband loads, in phase or
//! independent at each wheel (the second sees the speed dependence of the
//! wheels' responses to each other's loads, which in-phase loads partly cancel).

use num_complex::Complex64;
use railgreen_core::{Table, TableSet};
use std::f64::consts::TAU;

use super::writer::TableWriteError;

/// Alignment of the tables inside a set (bytes).
const ALIGN: usize = railgreen_core::table_set::SET_TABLE_ALIGN;

/// Parses `--speeds`: a list `10,20,35` or a range `MIN:MAX:STEP` (both ends
/// included; the last speed is MAX even when STEP does not divide the span).
///
/// ```
/// use railgreen_precompute::table::set::parse_speeds;
/// assert_eq!(parse_speeds("10:30:10").unwrap(), [10.0, 20.0, 30.0]);
/// assert_eq!(parse_speeds("10:25:10").unwrap(), [10.0, 20.0, 25.0]);
/// assert_eq!(parse_speeds("20, 30").unwrap(), [20.0, 30.0]);
/// assert!(parse_speeds("30,20").is_err());
/// assert!(parse_speeds("10:90:0").is_err());
/// ```
pub fn parse_speeds(text: &str) -> Result<Vec<f64>, String> {
    let number = |s: &str| {
        s.trim()
            .parse::<f64>()
            .map_err(|_| format!("`{}` is not a number", s.trim()))
    };
    let speeds = if text.contains(':') {
        let parts: Vec<&str> = text.split(':').collect();
        let [lo, hi, step] = parts[..] else {
            return Err("a range is MIN:MAX:STEP".into());
        };
        let (lo, hi, step) = (number(lo)?, number(hi)?, number(step)?);
        if !(step.is_finite() && step > 0.0 && hi.is_finite() && hi >= lo) {
            return Err("a range needs STEP > 0 and MAX ≥ MIN".into());
        }
        let count = ((hi - lo) / step + 1e-9).floor() as usize;
        if count >= railgreen_core::table_set::MAX_SPEEDS {
            return Err(format!(
                "more than {} speeds",
                railgreen_core::table_set::MAX_SPEEDS
            ));
        }
        let mut v: Vec<f64> = (0..=count).map(|j| lo + j as f64 * step).collect();
        if v.last()
            .is_some_and(|&last| hi - last > 1e-9 * hi.abs().max(1.0))
        {
            v.push(hi);
        }
        v
    } else {
        text.split(',').map(number).collect::<Result<_, _>>()?
    };
    if speeds.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err("every speed must be finite and > 0".into());
    }
    if speeds.windows(2).any(|w| w[1] <= w[0]) {
        return Err("speeds must be strictly increasing".into());
    }
    if speeds.is_empty() || speeds.len() > railgreen_core::table_set::MAX_SPEEDS {
        return Err("between 1 and 1024 speeds".into());
    }
    Ok(speeds)
}

/// Assembles validated tables (increasing speed, one scenario) into set bytes.
///
/// Errors: a table that is not valid, speeds not increasing, or tables of
/// different scenarios (checked by reading the result back with the core reader).
///
/// ```no_run
/// # fn tables() -> Vec<Vec<u8>> { unimplemented!() }
/// let set = railgreen_precompute::table::set::encode_table_set(&tables())?;
/// # Ok::<(), railgreen_precompute::table::writer::TableWriteError>(())
/// ```
pub fn encode_table_set(tables: &[Vec<u8>]) -> Result<Vec<u8>, TableWriteError> {
    let invalid = TableWriteError::InvalidSet;
    // Each table's speed from its header (offset 40, `docs/TABLE_FORMAT.md`);
    // the tables themselves are validated once, by reading the set back below.
    let speeds: Vec<f64> = tables
        .iter()
        .map(|t| {
            t.get(40..48)
                .and_then(|b| b.try_into().ok())
                .map_or(f64::NAN, f64::from_le_bytes)
        })
        .collect();
    let header_len = 32 + 16 * tables.len();
    let mut b =
        Vec::with_capacity(header_len + tables.iter().map(|t| t.len() + ALIGN).sum::<usize>());
    b.extend_from_slice(&railgreen_core::table_set::SET_MAGIC);
    b.extend_from_slice(&railgreen_core::table_set::SET_VERSION.to_le_bytes());
    b.extend_from_slice(&0u16.to_le_bytes());
    b.extend_from_slice(&(header_len as u32).to_le_bytes());
    b.extend_from_slice(&(tables.len() as u32).to_le_bytes());
    b.extend_from_slice(&[0u8; 12]);
    let mut offset = header_len.next_multiple_of(ALIGN);
    for (v, t) in speeds.iter().zip(tables) {
        let (o, l) = (u32::try_from(offset), u32::try_from(t.len()));
        let (Ok(o), Ok(l)) = (o, l) else {
            return Err(invalid("a table set must stay below 4 GiB".into()));
        };
        b.extend_from_slice(&v.to_le_bytes());
        b.extend_from_slice(&o.to_le_bytes());
        b.extend_from_slice(&l.to_le_bytes());
        offset = (offset + t.len()).next_multiple_of(ALIGN);
    }
    let crc = crc32fast::hash(&b);
    b[24..28].copy_from_slice(&crc.to_le_bytes());
    for t in tables {
        b.resize(b.len().next_multiple_of(ALIGN), 0);
        b.extend_from_slice(t);
    }
    let aligned = crate::run::simulate::AlignedBytes::new(&b);
    TableSet::from_bytes(aligned.bytes()).map_err(|e| invalid(e.to_string()))?;
    Ok(b)
}

/// The response of a table's row set at frequency `f_hz` (Hz): for every
/// stored phase p and receiver k, Σ_i Σ_l W_{k,i}(φ_p, l) e^{−iωl·dt} (m/N,
/// in-phase unit loads), the tail summed in closed form. `f_hz = 0`: the
/// static flexibility.
pub fn table_response(t: &Table<'_>, f_hz: f64) -> Vec<Complex64> {
    table_response_parts(t, f_hz).whole()
}

/// [`table_response`] split into the full-rate head (lags 0..H) and the
/// modal tail (lags H..), `[p][k]` order each.
#[derive(Debug, Clone, PartialEq)]
pub struct ResponseParts {
    /// Σ over the head's H lags, m/N.
    pub head: Vec<Complex64>,
    /// The modal tail in closed form, m/N (zero without a tail).
    pub tail: Vec<Complex64>,
    /// The part of `tail` in the modes after the leading run at or below
    /// the speed kernel's default split frequency
    /// (`railgreen_core::schedule::DEFAULT_TAIL_SPLIT_HZ`): what
    /// `SpeedBlend::Interpolated` takes from one table, m/N.
    pub tail_high: Vec<Complex64>,
}

impl ResponseParts {
    /// Head plus tail: [`table_response`].
    pub fn whole(&self) -> Vec<Complex64> {
        self.head
            .iter()
            .zip(&self.tail)
            .map(|(h, t)| h + t)
            .collect()
    }
}

/// The head and tail parts of [`table_response`] at `f_hz` (Hz).
pub fn table_response_parts(t: &Table<'_>, f_hz: f64) -> ResponseParts {
    let n = t.n_loads();
    let rows = table_response_rows(t, f_hz);
    let sum = |v: &[Complex64]| v.chunks(n.max(1)).map(|c| c.iter().sum()).collect();
    ResponseParts {
        head: sum(&rows.head),
        tail: sum(&rows.tail),
        tail_high: sum(&rows.tail_high),
    }
}

/// [`table_response_parts`] row by row: the response under load k to load
/// i alone, `[p][k][i]` order.
pub fn table_response_rows(t: &Table<'_>, f_hz: f64) -> ResponseParts {
    let (n, p, h) = (t.n_loads(), t.n_phases(), t.n_lags());
    let modes = t.modes();
    let m = modes.len();
    let step = Complex64::from_polar(1.0, -TAU * f_hz * t.dt_s());
    // S(z) = Σ_j z^j e^{−iωj dt}, for every pole and its conjugate.
    let geometric = |z: Complex64| (Complex64::new(1.0, 0.0) - z * step).inv();
    let sums: Vec<(Complex64, Complex64)> = modes
        .poles_re
        .iter()
        .zip(modes.poles_im)
        .map(|(&re, &im)| {
            let z = Complex64::new(re.into(), im.into());
            (geometric(z), geometric(z.conj()))
        })
        .collect();
    let head_phase: Vec<Complex64> = (0..h).map(|l| step.powu(l as u32)).collect();
    let tail_start = step.powu(h as u32);
    // the modes the speed kernel's split blend takes as low, by its own rule
    let low =
        railgreen_core::Kernel::new(t).low_modes(railgreen_core::schedule::DEFAULT_TAIL_SPLIT_HZ);
    let zero = Complex64::new(0.0, 0.0);
    let mut parts = ResponseParts {
        head: Vec::with_capacity(p * n * n),
        tail: Vec::with_capacity(p * n * n),
        tail_high: Vec::with_capacity(p * n * n),
    };
    for r in 0..p * n * n {
        let (ph, k, i) = (r / (n * n), (r / n) % n, r % n);
        let (mut head, mut tail, mut tail_high) = (zero, zero, zero);
        if let Some(row) = t.row(ph, k, i) {
            for (l, e) in head_phase.iter().enumerate() {
                head += e * f64::from(row.weight(l).unwrap_or(0.0));
            }
        }
        if let Some(c) = modes.coefficient_row(r) {
            let (a, b) = c.split_at(m);
            for (mode, ((a, b), (s, sc))) in a.iter().zip(b).zip(&sums).enumerate() {
                // Re z^j = (z^j + z̄^j)/2, Im z^j = (z^j − z̄^j)/(2i)
                let re = (s + sc) * 0.5;
                let im = (s - sc) * Complex64::new(0.0, -0.5);
                let term = tail_start * (re * f64::from(*a) + im * f64::from(*b));
                tail += term;
                if mode >= low {
                    tail_high += term;
                }
            }
        }
        parts.head.push(head);
        parts.tail.push(tail);
        parts.tail_high.push(tail_high);
    }
    parts
}

/// What using a table between its neighbours costs, for one pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairError {
    /// Speeds of the pair, m/s.
    pub speeds_m_per_s: (f64, f64),
    /// Relative difference of the two tables' harmonic responses at the
    /// reference frequency (RMS over phases, and over the frequencies of a
    /// band with [`speed_errors_over`]; worst receiver).
    pub harmonic_difference: f64,
    /// The part of `harmonic_difference` in the full-rate heads (lags
    /// below H: the first 7.5 ms of a modal table), against the same whole response.
    pub head_difference: f64,
    /// The part of `harmonic_difference` in the modal tails (lags H..).
    pub tail_difference: f64,
    /// The same for the static response.
    pub static_difference: f64,
    /// Estimated error of the nearest-speed output midway: half the difference.
    pub nearest: f64,
    /// Estimated error of the linear-in-speed output midway: an eighth of the
    /// second difference of the responses over this pair and a neighbour (0
    /// for a set of two speeds: no curvature can be measured).
    pub linear: f64,
    /// The part of `tail_difference` in the tails' modes above the split
    /// frequency ([`ResponseParts::tail_high`]).
    pub high_tail_difference: f64,
    /// The part of `interpolated` from reading the other table's low
    /// modes at the nearer stored phase instead of between two: 1/√12 of
    /// their change from one stored phase to the next (the RMS over a bay of
    /// the nearer phase's error), the larger of the pair's two tables. It
    /// does not shrink with the speed step.
    pub low_phase: f64,
    /// Estimated error of `SpeedBlend::Interpolated` (the tails' modes
    /// below the split blended, those above from one table): the linear
    /// estimate plus the high modes' whole difference (an upper bound over
    /// the bracket: the table that runs its whole tail may be the farther
    /// one) plus `low_phase`.
    pub interpolated: f64,
}

/// Per receiver k, RMS of `num` against RMS of `den` over every value of
/// k (values in `[..][k][group]` order: `group` = 1 for responses summed
/// over the loads, N for one value per load); the worst k.
fn ratio(num: &[Complex64], den: &[Complex64], n: usize, group: usize) -> f64 {
    let mut sums = vec![(0.0f64, 0.0f64); n];
    for (j, (x, y)) in num.iter().zip(den).enumerate() {
        if let Some(s) = sums.get_mut((j / group.max(1)) % n.max(1)) {
            s.0 += x.norm_sqr();
            s.1 += y.norm_sqr();
        }
    }
    sums.iter()
        .map(|&(e, d)| if d > 0.0 { (e / d).sqrt() } else { 0.0 })
        .fold(0.0, f64::max)
}

/// Relative RMS difference of response sets `a` and `b` against `a`.
fn relative(a: &[Complex64], b: &[Complex64], n: usize, group: usize) -> f64 {
    let diff: Vec<Complex64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    ratio(&diff, a, n, group)
}

/// The band of the random loads the speed steps are also judged on, Hz:
/// wheel–rail forces from roughness and wheel defects (the band of the
/// tests' seeded random loads).
pub const LOAD_BAND_HZ: (f64, f64) = (50.0, 1200.0);

/// `count` frequencies evenly spaced over `band_hz` (both ends included;
/// one frequency: the lower end), Hz.
///
/// ```
/// use railgreen_precompute::table::set::band_frequencies_hz;
/// assert_eq!(band_frequencies_hz((50.0, 1200.0), 3), [50.0, 625.0, 1200.0]);
/// ```
pub fn band_frequencies_hz(band_hz: (f64, f64), count: usize) -> Vec<f64> {
    let span = band_hz.1 - band_hz.0;
    let gaps = count.saturating_sub(1).max(1) as f64;
    (0..count)
        .map(|j| band_hz.0 + span * j as f64 / gaps)
        .collect()
}

/// Frequencies the broadband speed-step errors are summed over: 10 Hz
/// apart, finer than the half-power width of the track's slowest-decaying
/// waves (≈ 20 Hz at the pinned-pinned frequency).
pub const BAND_FREQUENCIES: usize = 116;

/// The errors of every neighbouring pair of `set` at `frequency_hz`.
///
/// The responses of all phases are compared at the same stored phases, so
/// the figures are the kernel's speed error alone (each table's own error
/// is reported by `inspect` per table). The linear estimate uses the second
/// difference `R(V_{b−1}) − 2R(V_b) + R(V_{b+1})` scaled to the pair's step
/// (uneven steps weighted by the divided difference).
pub fn speed_errors(set: &TableSet<'_>, frequency_hz: f64) -> Vec<PairError> {
    speed_errors_over(set, &[frequency_hz], LoadPhasing::InPhase)
}

/// The speed-step errors for random loads independent at every wheel over
/// [`LOAD_BAND_HZ`] ([`speed_errors_over`] on [`BAND_FREQUENCIES`]
/// frequencies): the second report of `precompute --speeds` and `inspect`.
pub fn random_load_speed_errors(set: &TableSet<'_>) -> Vec<PairError> {
    let band = band_frequencies_hz(LOAD_BAND_HZ, BAND_FREQUENCIES);
    speed_errors_over(set, &band, LoadPhasing::Independent)
}

/// How the loads of a broadband speed-step estimate relate to each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadPhasing {
    /// Equal loads in phase (the harmonic test case): the responses to
    /// each load add before they are compared.
    InPhase,
    /// Independent loads (random forces at each wheel): each load's
    /// response is compared on its own and the powers add.
    Independent,
}

/// [`speed_errors`] for loads of equal amplitude at every frequency of
/// `frequencies_hz` (a broadband load such as [`LOAD_BAND_HZ`] sampled by
/// [`band_frequencies_hz`]): each relative figure is the RMS over all
/// frequencies and phases of a difference against the RMS of the response,
/// the relative RMS error of the output under such loads.
pub fn speed_errors_over(
    set: &TableSet<'_>,
    frequencies_hz: &[f64],
    phasing: LoadPhasing,
) -> Vec<PairError> {
    let n = set.n_loads();
    let speeds: Vec<f64> = set.speeds_m_per_s().collect();
    let tables: Vec<Table<'_>> = (0..set.n_speeds()).filter_map(|s| set.table(s)).collect();
    // `[f][p][k]` (in phase) or `[f][p][k][i]` (independent): the ratios sum every k over all frequencies.
    let group = match phasing {
        LoadPhasing::InPhase => 1,
        LoadPhasing::Independent => n,
    };
    let parts: Vec<ResponseParts> = tables
        .iter()
        .map(|t| {
            let mut all = ResponseParts {
                head: Vec::new(),
                tail: Vec::new(),
                tail_high: Vec::new(),
            };
            for &f in frequencies_hz {
                let one = match phasing {
                    LoadPhasing::InPhase => table_response_parts(t, f),
                    LoadPhasing::Independent => table_response_rows(t, f),
                };
                all.head.extend(one.head);
                all.tail.extend(one.tail);
                all.tail_high.extend(one.tail_high);
            }
            all
        })
        .collect();
    let harmonic: Vec<Vec<Complex64>> = parts.iter().map(ResponseParts::whole).collect();
    // One part's difference between tables b and b + 1, against table b's whole response.
    let part_difference = |b: usize, part: fn(&ResponseParts) -> &[Complex64]| {
        let diff: Vec<Complex64> = part(&parts[b])
            .iter()
            .zip(part(&parts[b + 1]))
            .map(|(x, y)| x - y)
            .collect();
        ratio(&diff, &harmonic[b], n, group)
    };
    // Table b's low modes' change from each stored phase to the next, 1/√12
    // of it against its whole response: the nearer phase's RMS error.
    let low_phase = |b: usize| {
        let phases = tables[b].n_phases().max(1);
        let stride = n * group;
        let low: Vec<Complex64> = parts[b]
            .tail
            .iter()
            .zip(&parts[b].tail_high)
            .map(|(t, h)| t - h)
            .collect();
        let step: Vec<Complex64> = low
            .chunks(phases * stride)
            .flat_map(|block| {
                (0..phases * stride).map(move |j| {
                    let next = ((j / stride + 1) % phases) * stride + j % stride;
                    block.get(next).copied().unwrap_or_default()
                        - block.get(j).copied().unwrap_or_default()
                })
            })
            .collect();
        ratio(&step, &harmonic[b], n, group) / 12f64.sqrt()
    };
    let stat: Vec<Vec<Complex64>> = tables.iter().map(|t| table_response(t, 0.0)).collect();
    // Curvature at interior speed b: second divided difference times h²/8 of each pair.
    let curvature = |b: usize, h: f64| -> f64 {
        let (v0, v1, v2) = (speeds[b - 1], speeds[b], speeds[b + 1]);
        let (r0, r1, r2) = (&harmonic[b - 1], &harmonic[b], &harmonic[b + 1]);
        let second: Vec<Complex64> = r0
            .iter()
            .zip(r1)
            .zip(r2)
            .map(|((a, b), c)| {
                let d01 = (b - a) / (v1 - v0);
                let d12 = (c - b) / (v2 - v1);
                (d12 - d01) / (v2 - v0) * 2.0 * (h * h / 8.0)
            })
            .collect();
        ratio(&second, r1, n, group)
    };
    (0..tables.len().saturating_sub(1))
        .map(|b| {
            let h = speeds[b + 1] - speeds[b];
            let difference = relative(&harmonic[b], &harmonic[b + 1], n, group);
            let linear = match tables.len() {
                0..=2 => 0.0,
                len => {
                    let interior = [b, b + 1].into_iter().filter(|&j| j >= 1 && j + 1 < len);
                    interior.map(|j| curvature(j, h)).fold(0.0, f64::max)
                }
            };
            let high = part_difference(b, |r| &r.tail_high);
            let phase = low_phase(b).max(low_phase(b + 1));
            PairError {
                speeds_m_per_s: (speeds[b], speeds[b + 1]),
                harmonic_difference: difference,
                head_difference: part_difference(b, |r| &r.head),
                tail_difference: part_difference(b, |r| &r.tail),
                static_difference: relative(&stat[b], &stat[b + 1], n, 1),
                nearest: 0.5 * difference,
                linear,
                high_tail_difference: high,
                low_phase: phase,
                interpolated: linear + high + phase,
            }
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::run::simulate::AlignedBytes;
    use crate::table::writer::{Storage, TableSpec, TailModes, encode_table_with_tail};

    /// Slow modes (|z| 0.94, 0.90 at dt = 0.1 ms: 630 and 1040 1/s) at 700 Hz and 3.0 kHz.
    const POLES: [[f32; 2]; 2] = [[0.85, 0.4], [-0.3, 0.85]];

    /// A two-load, two-phase table with an 8-lag head and a two-mode tail;
    /// `head_scale` and `tail_scale` scale its weights.
    fn table(speed_m_per_s: f64, head_scale: f64, tail_scale: f64) -> Vec<u8> {
        table_with(speed_m_per_s, tail_scale, |j| {
            head_scale * 1e-9 * (1.0 + (j as f64 * 0.37).sin())
        })
    }

    /// [`table`] with head weight j (`[p][k][i][l]` order, 8 lags) given.
    fn table_with(speed_m_per_s: f64, tail_scale: f64, weight: impl Fn(usize) -> f64) -> Vec<u8> {
        table_with_tail(speed_m_per_s, weight, |j| {
            tail_scale * 1e-10 * (j as f64 * 0.91).cos()
        })
    }

    /// [`table_with`] with tail coefficient j (`[p][k][i][a_0, a_1, b_0, b_1]`) given.
    fn table_with_tail(
        speed_m_per_s: f64,
        weight: impl Fn(usize) -> f64,
        coefficient: impl Fn(usize) -> f64,
    ) -> Vec<u8> {
        let spec = TableSpec {
            n_loads: 2,
            n_phases: 2,
            n_lags: 8,
            memory_lags: 40,
            dt_s: 1e-4,
            speed_m_per_s,
            sleeper_bay_m: 0.6,
            load_positions_m: vec![0.0, 1.8],
            track_hash: 1,
            scenario_hash: 2,
            estimated_error: 1e-3,
            storage: Storage::F32,
        };
        let rows = 2 * 2 * 2;
        let weights: Vec<f64> = (0..rows * 8).map(weight).collect();
        let tail = TailModes {
            poles: POLES.to_vec(),
            coefficients: (0..rows * 4).map(coefficient).collect(),
        };
        encode_table_with_tail(&spec, &weights, &tail).unwrap()
    }

    /// The nearer phase's part of interpolated' estimate is the low
    /// modes' change from one stored phase to the next: none when they do
    /// not change, else 1/√12 of that change against the response (worst
    /// receiver), computed here from the response parts directly.
    #[test]
    fn the_nearer_phase_costs_the_low_modes_change_between_phases() {
        let heads = |j: usize| 1e-9 * (1.0 + (j as f64 * 0.37).sin());
        // row r = (p·2 + k)·2 + i: the phase p = r / 4 scales it by 1 + δ·p
        let tail = |delta: f64| {
            move |j: usize| {
                let (r, c) = (j / 4, j % 4);
                1e-10 * ((r % 4) as f64 * 0.91 + c as f64).cos() * (1.0 + delta * (r / 4) as f64)
            }
        };
        let f_hz = 300.0;
        for delta in [0.0, 0.2] {
            let bytes = [20.0, 30.0].map(|v| table_with_tail(v, heads, tail(delta)));
            let set = encode_table_set(&bytes).unwrap();
            let set = AlignedBytes::new(&set);
            let set = TableSet::from_bytes(set.bytes()).unwrap();
            let (in_phase, independent) = (
                speed_errors(&set, f_hz)[0].low_phase,
                random_load_speed_errors(&set)[0].low_phase,
            );
            // mode 0 (700 Hz) is low, mode 1 (3.0 kHz) high; P = 2
            let one = AlignedBytes::new(&bytes[0]);
            let parts = table_response_parts(&Table::from_bytes(one.bytes()).unwrap(), f_hz);
            let (whole, n) = (parts.whole(), 2);
            let low = |p: usize, k: usize| parts.tail[p * n + k] - parts.tail_high[p * n + k];
            let expected = (0..n)
                .map(|k| {
                    let change: f64 = (0..2)
                        .map(|p| (low((p + 1) % 2, k) - low(p, k)).norm_sqr())
                        .sum();
                    let size: f64 = (0..2).map(|p| whole[p * n + k].norm_sqr()).sum();
                    (change / size).sqrt() / 12f64.sqrt()
                })
                .fold(0.0, f64::max);
            if delta == 0.0 {
                assert_eq!((in_phase, independent), (0.0, 0.0));
            } else {
                assert!(expected > 1e-3, "{expected:e}");
                assert!(
                    (in_phase - expected).abs() <= 1e-12 * expected,
                    "{in_phase:e} vs {expected:e}"
                );
                assert!(independent > 1e-3, "{independent:e}");
            }
        }
    }

    #[test]
    fn head_and_tail_parts_sum_to_the_response_summed_lag_by_lag() {
        let bytes = AlignedBytes::new(&table(20.0, 1.0, 1.0));
        let t = Table::from_bytes(bytes.bytes()).unwrap();
        let (f_hz, n, h) = (700.0, 2, 8);
        let parts = table_response_parts(&t, f_hz);
        let whole = table_response(&t, f_hz);
        // Reference: the tail's weights W(l) = Σ_m a Re z^(l−H) + b Im z^(l−H),
        // summed explicitly until they have died out (|z| ≤ 0.67).
        let modes = t.modes();
        let w = |l: usize| Complex64::from_polar(1.0, -TAU * f_hz * 1e-4 * l as f64);
        for ph in 0..2 {
            for k in 0..n {
                let (mut head, mut tail) = (Complex64::default(), Complex64::default());
                for i in 0..n {
                    let row = t.row(ph, k, i).unwrap();
                    for l in 0..h {
                        head += w(l) * f64::from(row.weight(l).unwrap());
                    }
                    let c = modes.coefficient_row((ph * n + k) * n + i).unwrap();
                    for (m, z) in POLES.iter().enumerate() {
                        let z = Complex64::new(z[0].into(), z[1].into());
                        for j in 0..400 {
                            let zj = z.powu(j as u32);
                            let weight = f64::from(c[m]) * zj.re + f64::from(c[2 + m]) * zj.im;
                            tail += w(h + j) * weight;
                        }
                    }
                }
                let r = ph * n + k;
                assert!(
                    (parts.head[r] - head).norm() < 1e-12 * head.norm(),
                    "head {r}"
                );
                assert!(
                    (parts.tail[r] - tail).norm() < 1e-9 * tail.norm(),
                    "tail {r}"
                );
                assert!((whole[r] - parts.head[r] - parts.tail[r]).norm() < 1e-24);
            }
        }
    }

    #[test]
    fn speed_errors_say_whether_the_heads_or_the_tails_differ() {
        let errors = |b: Vec<u8>| {
            let set = encode_table_set(&[table(20.0, 1.0, 1.0), b]).unwrap();
            let set = AlignedBytes::new(&set);
            speed_errors(&TableSet::from_bytes(set.bytes()).unwrap(), 300.0)[0]
        };
        let heads = errors(table(30.0, 1.1, 1.0));
        assert!(heads.head_difference > 1e-3, "{heads:?}");
        assert_eq!(heads.tail_difference, 0.0);
        assert!((heads.head_difference - heads.harmonic_difference).abs() < 1e-12);
        let tails = errors(table(30.0, 1.0, 1.5));
        assert_eq!(tails.head_difference, 0.0);
        assert!(tails.tail_difference > 1e-3, "{tails:?}");
        assert!((tails.tail_difference - tails.harmonic_difference).abs() < 1e-12);
        assert!((tails.nearest - 0.5 * tails.harmonic_difference).abs() < 1e-15);
        // linear heads leave the tails' half difference (no curvature with two speeds)
        assert_eq!(tails.linear, 0.0);
        // mode 0 (700 Hz) is below the 1.5 kHz split, mode 1 (3.0 kHz) above:
        // the interpolated blend keeps the high one's whole difference
        let high = tails.high_tail_difference;
        assert!(high > 1e-4 && high < tails.tail_difference, "{tails:?}");
        // the tail's coefficients vary with the phase: the nearer phase costs
        // the same in both pairs, whose tails share their low modes' phase change
        assert!(tails.low_phase > 0.0 && heads.low_phase > 0.0, "{tails:?}");
        assert!((tails.interpolated - high - tails.low_phase).abs() < 1e-15);
        assert_eq!(heads.interpolated, heads.low_phase);
    }

    /// Heads that differ by +δ from the own load and −δ from the other:
    /// in phase the two changes cancel at every frequency, independent loads
    /// see both.
    #[test]
    fn independent_loads_see_what_in_phase_loads_cancel() {
        let base = |j: usize| 1e-9 * (1.0 + (j as f64 * 0.37).sin());
        // row r = (p·2 + k)·2 + i of weight j; δ on lag 3 of every row
        let shifted = move |j: usize| {
            let (r, l) = (j / 8, j % 8);
            let own = (r / 2) % 2 == r % 2;
            let delta = if l == 3 { 2e-11 } else { 0.0 };
            base(j) + if own { delta } else { -delta }
        };
        let set = encode_table_set(&[table_with(20.0, 1.0, base), table_with(30.0, 1.0, shifted)])
            .unwrap();
        let set = AlignedBytes::new(&set);
        let set = TableSet::from_bytes(set.bytes()).unwrap();
        let band = band_frequencies_hz((50.0, 1200.0), 24);
        let in_phase = speed_errors_over(&set, &band, LoadPhasing::InPhase)[0];
        let independent = speed_errors_over(&set, &band, LoadPhasing::Independent)[0];
        // (the f32 rounding of the stored weights is all that is left)
        assert!(in_phase.harmonic_difference < 1e-7, "{in_phase:?}");
        assert!(independent.head_difference > 1e-3, "{independent:?}");
        assert_eq!(independent.tail_difference, 0.0);
        // one frequency in phase is speed_errors
        assert_eq!(
            speed_errors_over(&set, &[300.0], LoadPhasing::InPhase),
            speed_errors(&set, 300.0)
        );
    }
}
