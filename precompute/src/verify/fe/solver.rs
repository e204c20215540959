//! The finite-element model's public face: static, frequency-domain, harmonic and moving-load solutions.

use super::mesh::{Mesh, MeshSpec};
use super::newmark::Newmark;
use super::sparse::{SpdFactor, solve_complex};
use super::{FeConfig, FeError};
use crate::model::track::Track;
use num_complex::Complex64;
use std::f64::consts::PI;

/// A finite track discretized in space and time, with its Newmark operator factorized.
#[derive(Debug)]
pub struct FeModel {
    pub(super) cfg: FeConfig,
    pub(super) mesh: Mesh,
    pub(super) newmark: Newmark,
}

/// The record of a moving-load run: one entry per time step, `0..=n_steps`.
#[derive(Debug, Clone, PartialEq)]
pub struct FeRun {
    /// Times `t_n = n dt`, s.
    pub t_s: Vec<f64>,
    /// Position of every load at `t_n` (`x_m[n][i]`), m.
    pub x_m: Vec<Vec<f64>>,
    /// Force of every load at `t_n`, N.
    pub force_n: Vec<Vec<f64>>,
    /// Rail displacement under every load at `t_n`, m (positive in the direction of the load).
    pub w_m: Vec<Vec<f64>>,
}

/// Complex amplitudes of a harmonic steady state fitted by least squares.
#[derive(Debug, Clone, PartialEq)]
pub struct HarmonicFit {
    /// `W` with `w(t) = Re(W e^{i omega t})` per unit force amplitude at every read position, m/N.
    pub amplitude: Vec<Complex64>,
    /// Largest relative change of `W` between the last two fit windows (a steady-state indicator).
    pub drift: f64,
    /// Number of time steps simulated.
    pub steps: usize,
}

impl FeModel {
    /// Mesh `track` and factorize the Newmark operator of `cfg`.
    pub fn new(track: &Track, cfg: &FeConfig) -> Result<Self, FeError> {
        cfg.validate()?;
        track.validate().map_err(FeError::Track)?;
        let s = &track.support;
        if track.rail.eta != 0.0 || s.has_hysteretic_loss() {
            return Err(FeError::Unsupported(format!(
                "hysteretic loss factors (rail.eta = {}, support pad/ballast/subgrade eta = \
                 {}/{}/{}) are frequency-domain only; set them to 0 (use viscous damping) for \
                 the time-domain model",
                track.rail.eta,
                s.pad_eta(),
                s.ballast_eta(),
                s.subgrade_eta()
            )));
        }
        let mesh = Mesh::new(
            track,
            &MeshSpec {
                n_bays: cfg.n_bays,
                elements_per_bay: cfg.elements_per_bay,
                absorber_bays: cfg.margin_bays,
                absorber_rate_per_s: cfg.absorber_rate_per_s,
            },
        );
        let newmark = Newmark::new(&mesh, cfg.dt_s)?;
        Ok(FeModel {
            cfg: cfg.clone(),
            mesh,
            newmark,
        })
    }

    /// The settings the model was built with.
    pub fn config(&self) -> &FeConfig {
        &self.cfg
    }

    /// Number of degrees of freedom.
    pub fn n_dofs(&self) -> usize {
        self.mesh.n_dofs
    }

    /// Entries of the Cholesky factor of the Newmark matrix and of the fused `[M, C]` product (cost per step).
    pub fn sparsity(&self) -> (usize, usize) {
        self.newmark.sizes()
    }

    /// Rail length `n_bays d`, m.
    pub fn length_m(&self) -> f64 {
        self.mesh.length_m()
    }

    /// Time step, s.
    pub fn dt_s(&self) -> f64 {
        self.cfg.dt_s
    }

    /// The measuring zone `[margin_bays d, (n_bays - margin_bays) d]`, m.
    pub fn measuring_zone_m(&self) -> (f64, f64) {
        let a = self.cfg.margin_bays as f64 * self.mesh.bay_m;
        (a, self.length_m() - a)
    }

    /// Rail displacement `w` (m) at `x_m` from the degree-of-freedom vector `u`, with the local
    /// correction for the point loads `(x_j, P_j)` standing in the same element.
    pub(super) fn read(&self, u: &[f64], x_m: f64, loads: &[(f64, f64)]) -> Result<f64, FeError> {
        let (e, xi) = self.mesh.locate(x_m).ok_or(FeError::OffRail { x_m })?;
        let d = self.mesh.element_dofs(e);
        let n = self.mesh.elem.shape_w(xi);
        let mut w: f64 = (0..4).map(|k| n[k] * u[d[k]]).sum();
        if self.cfg.local_correction {
            for &(xj, pj) in loads {
                if let Some((ej, xij)) = self.mesh.locate(xj) {
                    if ej == e {
                        w += pj * self.mesh.elem.clamped_response(xij, xi);
                    }
                }
            }
        }
        Ok(w)
    }

    /// Static rail displacement at every `xs_m` for a unit force at `x_load_m` (stiffness `K` only), m/N.
    pub fn static_deflections(&self, x_load_m: f64, xs_m: &[f64]) -> Result<Vec<f64>, FeError> {
        let factor = SpdFactor::new(self.mesh.n_dofs, &[(&self.mesh.k, 1.0)])?;
        let mut f = vec![0.0; self.mesh.n_dofs];
        let (d, n) = self
            .mesh
            .weights(x_load_m)
            .ok_or(FeError::OffRail { x_m: x_load_m })?;
        for k in 0..4 {
            f[d[k]] += n[k];
        }
        factor.solve_in_place(&mut f, &mut factor.scratch());
        xs_m.iter()
            .map(|&x| self.read(&f, x, &[(x_load_m, 1.0)]))
            .collect()
    }

    /// Static rail displacement at `x_read_m` for a unit force at `x_load_m`, m/N.
    pub fn static_deflection(&self, x_load_m: f64, x_read_m: f64) -> Result<f64, FeError> {
        Ok(self.static_deflections(x_load_m, &[x_read_m])?[0])
    }

    /// Frequency response of the FE matrices, `(K + i omega C - omega^2 M)^-1`: `w` at `xs_m` per unit force at `x_load_m`, m/N.
    ///
    /// Same `e^{i omega t}` convention as the receptance solvers; no time
    /// discretization (the Newmark steady state at `omega` equals this at
    /// `(2/dt) tan(omega dt / 2)`).
    pub fn harmonic_response(
        &self,
        omega_rad_s: f64,
        x_load_m: f64,
        xs_m: &[f64],
    ) -> Result<Vec<Complex64>, FeError> {
        if !omega_rad_s.is_finite() {
            return Err(FeError::BadInput(format!(
                "angular frequency {omega_rad_s}"
            )));
        }
        let n = self.mesh.n_dofs;
        let (d, sh) = self
            .mesh
            .weights(x_load_m)
            .ok_or(FeError::OffRail { x_m: x_load_m })?;
        let mut f = vec![Complex64::from(0.0); n];
        for k in 0..4 {
            f[d[k]] += sh[k];
        }
        let m = &self.mesh;
        solve_complex(
            n,
            &[
                (&m.k, Complex64::from(1.0)),
                (&m.c, Complex64::new(0.0, omega_rad_s)),
                (&m.m, Complex64::from(-omega_rad_s * omega_rad_s)),
            ],
            &mut f,
        )?;
        let (re, im): (Vec<f64>, Vec<f64>) = f.iter().map(|z| (z.re, z.im)).unzip();
        xs_m.iter()
            .map(|&x| {
                // The local correction is static (real); it adds to the real part.
                let w_re = self.read(&re, x, &[(x_load_m, 1.0)])?;
                let w_im = self.read(&im, x, &[])?;
                Ok(Complex64::new(w_re, w_im))
            })
            .collect()
    }

    /// Harmonic steady state by time stepping: a stationary force `ramp(t) cos(2 pi f t)` (N) at `x_load_m`.
    ///
    /// The amplitude ramps up smoothly (`(1 - cos)/2`) over `ramp_s` to limit
    /// the transient; the run lasts `duration_s`; `W` is fitted (`a cos +
    /// b sin + c`, least squares) over the last `fit_periods` whole periods,
    /// and again over the `fit_periods` before them for the drift indicator.
    pub fn harmonic_steady_state(
        &self,
        x_load_m: f64,
        freq_hz: f64,
        xs_m: &[f64],
        ramp_s: f64,
        duration_s: f64,
        fit_periods: usize,
    ) -> Result<HarmonicFit, FeError> {
        if !(freq_hz.is_finite() && freq_hz > 0.0) {
            return Err(FeError::BadInput(format!("frequency {freq_hz} Hz")));
        }
        if !(ramp_s.is_finite() && ramp_s >= 0.0 && duration_s.is_finite()) {
            return Err(FeError::BadInput(format!(
                "ramp {ramp_s} s, duration {duration_s} s"
            )));
        }
        let dt = self.cfg.dt_s;
        let omega = 2.0 * PI * freq_hz;
        let per_fit = (fit_periods.max(1) as f64 / freq_hz / dt).round() as usize;
        let n_steps = (duration_s / dt).round() as usize;
        if n_steps < 2 * per_fit + 1 || per_fit < 4 {
            return Err(FeError::BadInput(format!(
                "duration {duration_s} s is shorter than two fit windows of {fit_periods} periods \
                 at dt = {dt} s"
            )));
        }
        let ramp = |t: f64| {
            if t >= ramp_s {
                1.0
            } else {
                0.5 * (1.0 - (PI * t / ramp_s).cos())
            }
        };
        let hist = self.simulate(
            &[x_load_m],
            n_steps,
            |_, t| ramp(t) * (omega * t).cos(),
            xs_m,
        )?;
        let t: Vec<f64> = (0..=n_steps).map(|n| n as f64 * dt).collect();
        let fit = |from: usize, to: usize, j: usize| -> Complex64 {
            // Normal equations of w = a cos + b sin + c.
            let mut g = [[0.0; 3]; 3];
            let mut r = [0.0; 3];
            for n in from..to {
                let b = [(omega * t[n]).cos(), (omega * t[n]).sin(), 1.0];
                for p in 0..3 {
                    r[p] += b[p] * hist[n][j];
                    for q in 0..3 {
                        g[p][q] += b[p] * b[q];
                    }
                }
            }
            let s = solve3(g, r);
            Complex64::new(s[0], -s[1])
        };
        let end = n_steps + 1;
        let mut amplitude = Vec::with_capacity(xs_m.len());
        let mut drift: f64 = 0.0;
        for j in 0..xs_m.len() {
            let last = fit(end - per_fit, end, j);
            let before = fit(end - 2 * per_fit, end - per_fit, j);
            drift = drift.max((last - before).norm() / last.norm().max(f64::MIN_POSITIVE));
            amplitude.push(last);
        }
        Ok(HarmonicFit {
            amplitude,
            drift,
            steps: n_steps,
        })
    }

    /// Fails unless loads starting at `positions_m` and moving at `speed_m_per_s` stay inside
    /// the measuring zone for `n_steps` steps.
    pub(super) fn check_paths(
        &self,
        speed_m_per_s: f64,
        positions_m: &[f64],
        n_steps: usize,
    ) -> Result<(), FeError> {
        if !speed_m_per_s.is_finite() {
            return Err(FeError::BadInput(format!("speed {speed_m_per_s} m/s")));
        }
        let t_end = n_steps as f64 * self.cfg.dt_s;
        self.check_travel(speed_m_per_s * t_end, positions_m)
    }

    /// Fails unless loads starting at `positions_m` and moving by up to
    /// `travel_m` stay inside the measuring zone.
    fn check_travel(&self, travel_m: f64, positions_m: &[f64]) -> Result<(), FeError> {
        if !travel_m.is_finite() {
            return Err(FeError::BadInput(format!(
                "travelled distance {travel_m} m"
            )));
        }
        let zone = self.measuring_zone_m();
        for (i, &a) in positions_m.iter().enumerate() {
            if !a.is_finite() {
                return Err(FeError::BadInput(format!("position of load {i}: {a}")));
            }
            for x in [a, a + travel_m] {
                if !(zone.0..=zone.1).contains(&x) {
                    return Err(FeError::OutsideMeasuringZone {
                        load: i,
                        x_m: x,
                        zone_m: zone,
                    });
                }
            }
        }
        Ok(())
    }

    /// Moving loads: load `i` at `positions_m[i] + speed t` with force `loads(i, t)` (N), `n_steps` steps.
    ///
    /// Each force is distributed onto the element it stands on by the
    /// element's `w` shape functions (consistent nodal loads), and the
    /// displacement under it is read back with the same functions. The track
    /// starts at rest in static equilibrium under the loads at `t = 0` (no
    /// initial velocity: the short transient of suddenly reaching `speed`
    /// decays with the track's damping). Every load must stay inside
    /// [`Self::measuring_zone_m`] for the whole run.
    pub fn run_moving_loads(
        &self,
        speed_m_per_s: f64,
        positions_m: &[f64],
        loads: impl Fn(usize, f64) -> f64,
        n_steps: usize,
    ) -> Result<FeRun, FeError> {
        self.check_paths(speed_m_per_s, positions_m, n_steps)?;
        self.run_moving_loads_along(&|t| speed_m_per_s * t, positions_m, loads, n_steps)
    }

    /// [`Self::run_moving_loads`] for a train that changes speed: load `i`
    /// at `positions_m[i] + distance(t)`, `distance` non-decreasing from
    /// `distance(0) = 0` (m; e.g. `SpeedProfile::distance_m`).
    pub fn run_moving_loads_along(
        &self,
        distance_m: &dyn Fn(f64) -> f64,
        positions_m: &[f64],
        loads: impl Fn(usize, f64) -> f64,
        n_steps: usize,
    ) -> Result<FeRun, FeError> {
        let dt = self.cfg.dt_s;
        self.check_travel(distance_m(n_steps as f64 * dt), positions_m)?;
        let n_loads = positions_m.len();
        let mut run = FeRun {
            t_s: Vec::with_capacity(n_steps + 1),
            x_m: Vec::with_capacity(n_steps + 1),
            force_n: Vec::with_capacity(n_steps + 1),
            w_m: Vec::with_capacity(n_steps + 1),
        };
        let mut forces = vec![0.0; n_loads];
        let mut xs = vec![0.0; n_loads];
        self.integrate(n_steps, |n, u, f| {
            let t = n as f64 * dt;
            if f.is_some() {
                for i in 0..n_loads {
                    xs[i] = positions_m[i] + distance_m(t);
                    forces[i] = loads(i, t);
                    if !forces[i].is_finite() {
                        return Err(FeError::BadInput(format!(
                            "load {i} is {} at t = {t} s",
                            forces[i]
                        )));
                    }
                }
            }
            if let Some(u) = u {
                run.t_s.push(t);
                run.x_m.push(xs.clone());
                run.force_n.push(forces.clone());
                let here: Vec<(f64, f64)> =
                    xs.iter().copied().zip(forces.iter().copied()).collect();
                let mut w = Vec::with_capacity(n_loads);
                for &x in &xs {
                    w.push(self.read(u, x, &here)?);
                }
                run.w_m.push(w);
            }
            if let Some(f) = f {
                for i in 0..n_loads {
                    let (d, sh) = self
                        .mesh
                        .weights(xs[i])
                        .ok_or(FeError::OffRail { x_m: xs[i] })?;
                    for k in 0..4 {
                        f[d[k]] += forces[i] * sh[k];
                    }
                }
            }
            Ok(())
        })?;
        Ok(run)
    }

    /// Stationary loads at `positions_m` with forces `load(i, t)`: `w` at `xs_m` for every step `0..=n_steps`.
    fn simulate(
        &self,
        positions_m: &[f64],
        n_steps: usize,
        load: impl Fn(usize, f64) -> f64,
        xs_m: &[f64],
    ) -> Result<Vec<Vec<f64>>, FeError> {
        let dt = self.cfg.dt_s;
        let mut here: Vec<(f64, f64)> = positions_m.iter().map(|&x| (x, 0.0)).collect();
        let mut weights = Vec::with_capacity(positions_m.len());
        for &x in positions_m {
            weights.push(self.mesh.weights(x).ok_or(FeError::OffRail { x_m: x })?);
        }
        for &x in xs_m {
            self.mesh.weights(x).ok_or(FeError::OffRail { x_m: x })?;
        }
        let mut out = Vec::with_capacity(n_steps + 1);
        self.integrate(n_steps, |n, u, f| {
            let t = n as f64 * dt;
            if let Some(u) = u {
                out.push(
                    xs_m.iter()
                        .map(|&x| self.read(u, x, &here))
                        .collect::<Result<_, _>>()?,
                );
            }
            if let Some(f) = f {
                for (i, (d, sh)) in weights.iter().enumerate() {
                    let p = load(i, t);
                    if !p.is_finite() {
                        return Err(FeError::BadInput(format!("load {i} is {p} at t = {t} s")));
                    }
                    here[i].1 = p;
                    for k in 0..4 {
                        f[d[k]] += p * sh[k];
                    }
                }
            }
            Ok(())
        })?;
        Ok(out)
    }

    /// The time loop. `visit(n, u, f)` is called at every step `n` twice: first with
    /// `f = Some(load vector)` to add the forces at `t_n` (for `n = 0`: the static start),
    /// then with `u = Some(displacements at t_n)` to record.
    fn integrate(
        &self,
        n_steps: usize,
        mut visit: impl FnMut(usize, Option<&[f64]>, Option<&mut [f64]>) -> Result<(), FeError>,
    ) -> Result<(), FeError> {
        let n = self.mesh.n_dofs;
        let mut f0 = vec![0.0; n];
        visit(0, None, Some(&mut f0))?;
        if f0.iter().any(|&v| v != 0.0) {
            let k = SpdFactor::new(n, &[(&self.mesh.k, 1.0)])?;
            k.solve_in_place(&mut f0, &mut k.scratch());
        }
        let mut state = self.newmark.start(f0);
        visit(0, Some(&state.u), None)?;
        let mut err = Ok(());
        for step in 1..=n_steps {
            self.newmark
                .step(&mut state, |f| err = visit(step, None, Some(f)));
            err.clone()?;
            visit(step, Some(&state.u), None)?;
        }
        Ok(())
    }
}

/// Solve a symmetric positive definite 3×3 system (Cholesky; the fit's normal equations).
fn solve3(g: [[f64; 3]; 3], r: [f64; 3]) -> [f64; 3] {
    let mut l = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            l[i][j] = if i == j {
                (g[i][i] - s).max(f64::MIN_POSITIVE).sqrt()
            } else {
                (g[i][j] - s) / l[j][j]
            };
        }
    }
    let mut y = [0.0; 3];
    for i in 0..3 {
        y[i] = (r[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>()) / l[i][i];
    }
    let mut x = [0.0; 3];
    for i in (0..3).rev() {
        x[i] = (y[i] - (i + 1..3).map(|k| l[k][i] * x[k]).sum::<f64>()) / l[i][i];
    }
    x
}
