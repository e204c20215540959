//! Two-node Timoshenko beam element with interdependent (exact static) interpolation and consistent mass.
//!
//! Degrees of freedom `[w1, theta1, w2, theta2]` (m, rad), `theta` of the
//! same sense as `dw/dx` (DESIGN.md §2: shear strain `w' - theta`).
//!
//! Why this element. The "interdependent interpolation element" (IIE,
//! Reddy 1997; Friedman & Kosmatka 1993) interpolates `w` by cubics and
//! `theta` by quadratics whose coefficients depend on the shear parameter
//! `phi = 12 E I / (kappa mu S L^2)`, chosen so that every shape function is
//! an exact solution of the static homogeneous Timoshenko equations
//! (constant shear strain, `E I theta'' + kappa mu S (w' - theta) = 0`).
//! Consequences: the stiffness matrix is the exact static one (no shear
//! locking for any `phi`, nodal displacements exact for nodal loads, so a
//! rail on discrete supports at nodes is statically exact whatever the mesh),
//! and the consistent mass built from the same functions (translation `m` on
//! `N_w`, rotary inertia `rho I` on `N_theta`) gives eigenfrequency errors of
//! order `(k L)^4`. Linear `w`/`theta` elements with reduced integration are
//! locking-free too but only `O((k L)^2)` accurate: for the same accuracy on
//! the pinned-pinned resonance they need several times more degrees of
//! freedom (and a correspondingly longer solve per time step).

/// Gauss–Legendre 4-point rule on `[0, 1]`: exact for polynomials of degree 7.
const GAUSS4: [(f64, f64); 4] = [
    (0.069_431_844_202_973_71, 0.173_927_422_568_726_93),
    (0.330_009_478_207_571_87, 0.326_072_577_431_273_07),
    (0.669_990_521_792_428_1, 0.326_072_577_431_273_07),
    (0.930_568_155_797_026_3, 0.173_927_422_568_726_93),
];

/// One Timoshenko beam element of length `len_m` with its section properties.
#[derive(Debug, Clone, Copy)]
pub struct TimoshenkoElement {
    /// Length `L`, m.
    pub len_m: f64,
    /// Bending stiffness `E I`, N m².
    pub bending: f64,
    /// Shear stiffness `kappa mu S`, N.
    pub shear: f64,
    /// Mass per length `m`, kg/m.
    pub mass: f64,
    /// Rotary inertia per length `rho I`, kg m.
    pub rotary: f64,
}

impl TimoshenkoElement {
    /// Shear parameter `phi = 12 E I / (kappa mu S L^2)` (0: Euler–Bernoulli).
    pub fn phi(&self) -> f64 {
        12.0 * self.bending / (self.shear * self.len_m * self.len_m)
    }

    /// Shape functions of `w` at `xi = x / L` in `[0, 1]`: `w(x) = N · u`.
    pub fn shape_w(&self, xi: f64) -> [f64; 4] {
        let (p, l) = (self.phi(), self.len_m);
        let s = 1.0 / (1.0 + p);
        let (x2, x3) = (xi * xi, xi * xi * xi);
        [
            s * (2.0 * x3 - 3.0 * x2 - p * xi + 1.0 + p),
            s * l * (x3 - (2.0 + 0.5 * p) * x2 + (1.0 + 0.5 * p) * xi),
            s * (-2.0 * x3 + 3.0 * x2 + p * xi),
            s * l * (x3 - (1.0 - 0.5 * p) * x2 - 0.5 * p * xi),
        ]
    }

    /// `d/dx` of [`Self::shape_w`] at `xi`, 1/m.
    pub fn shape_w_dx(&self, xi: f64) -> [f64; 4] {
        let (p, l) = (self.phi(), self.len_m);
        let s = 1.0 / (1.0 + p);
        let x2 = xi * xi;
        [
            s * (6.0 * x2 - 6.0 * xi - p) / l,
            s * (3.0 * x2 - (4.0 + p) * xi + 1.0 + 0.5 * p),
            s * (-6.0 * x2 + 6.0 * xi + p) / l,
            s * (3.0 * x2 - (2.0 - p) * xi - 0.5 * p),
        ]
    }

    /// Shape functions of `theta` at `xi`: `theta(x) = N_theta · u`.
    pub fn shape_theta(&self, xi: f64) -> [f64; 4] {
        let (p, l) = (self.phi(), self.len_m);
        let s = 1.0 / (1.0 + p);
        let x2 = xi * xi;
        [
            s * 6.0 * (x2 - xi) / l,
            s * (3.0 * x2 - (4.0 + p) * xi + 1.0 + p),
            -s * 6.0 * (x2 - xi) / l,
            s * (3.0 * x2 - (2.0 - p) * xi),
        ]
    }

    /// `d/dx` of [`Self::shape_theta`] at `xi`, 1/m.
    pub fn shape_theta_dx(&self, xi: f64) -> [f64; 4] {
        let (p, l) = (self.phi(), self.len_m);
        let s = 1.0 / (1.0 + p);
        [
            s * 6.0 * (2.0 * xi - 1.0) / (l * l),
            s * (6.0 * xi - 4.0 - p) / l,
            -s * 6.0 * (2.0 * xi - 1.0) / (l * l),
            s * (6.0 * xi - 2.0 + p) / l,
        ]
    }

    /// Exact static stiffness matrix (closed form), N/m, N, N m.
    pub fn stiffness(&self) -> [[f64; 4]; 4] {
        let (p, l) = (self.phi(), self.len_m);
        let c = self.bending / ((1.0 + p) * l * l * l);
        let (a, b, d, e) = (12.0, 6.0 * l, (4.0 + p) * l * l, (2.0 - p) * l * l);
        [
            [c * a, c * b, -c * a, c * b],
            [c * b, c * d, -c * b, c * e],
            [-c * a, -c * b, c * a, -c * b],
            [c * b, c * e, -c * b, c * d],
        ]
    }

    /// Stiffness from the strain energy `∫ E I theta'^2 + kappa mu S (w' - theta)^2` by quadrature (a check of [`Self::stiffness`]).
    pub fn stiffness_by_quadrature(&self) -> [[f64; 4]; 4] {
        let mut k = [[0.0; 4]; 4];
        for &(xi, wt) in &GAUSS4 {
            let bt = self.shape_theta_dx(xi);
            let (nw, nt) = (self.shape_w_dx(xi), self.shape_theta(xi));
            let g: [f64; 4] = std::array::from_fn(|i| nw[i] - nt[i]);
            for i in 0..4 {
                for j in 0..4 {
                    k[i][j] +=
                        wt * self.len_m * (self.bending * bt[i] * bt[j] + self.shear * g[i] * g[j]);
                }
            }
        }
        k
    }

    /// Displacement at `xi_read` of this element clamped at both ends under a unit force at `xi_load`, m/N.
    ///
    /// The exact static field inside a loaded element is the shape-function
    /// interpolation of its (exact) nodal values plus this local term: the
    /// Timoshenko shear kink and bending bubble under a point force, which no
    /// smooth interpolation holds. Computed exactly by splitting the element
    /// at the load into two exact-static elements.
    pub fn clamped_response(&self, xi_load: f64, xi_read: f64) -> f64 {
        let a = xi_load * self.len_m;
        let b = self.len_m - a;
        if !(a > 1e-9 * self.len_m && b > 1e-9 * self.len_m) {
            return 0.0;
        }
        let left = TimoshenkoElement { len_m: a, ..*self };
        let right = TimoshenkoElement { len_m: b, ..*self };
        let (kl, kr) = (left.stiffness(), right.stiffness());
        // Free node at the load: [w, theta], K = K_left[2..4, 2..4] + K_right[0..2, 0..2].
        let k = [
            [kl[2][2] + kr[0][0], kl[2][3] + kr[0][1]],
            [kl[3][2] + kr[1][0], kl[3][3] + kr[1][1]],
        ];
        let det = k[0][0] * k[1][1] - k[0][1] * k[1][0];
        let (w, th) = (k[1][1] / det, -k[1][0] / det);
        let x = xi_read * self.len_m;
        if x <= a {
            let n = left.shape_w(x / a);
            n[2] * w + n[3] * th
        } else {
            let n = right.shape_w((x - a) / b);
            n[0] * w + n[1] * th
        }
    }

    /// Consistent mass matrix `∫ m N_w^T N_w + rho I N_theta^T N_theta dx` (exact quadrature), kg, kg m, kg m².
    pub fn mass_matrix(&self) -> [[f64; 4]; 4] {
        let mut m = [[0.0; 4]; 4];
        for &(xi, wt) in &GAUSS4 {
            let (nw, nt) = (self.shape_w(xi), self.shape_theta(xi));
            for i in 0..4 {
                for j in 0..4 {
                    m[i][j] +=
                        wt * self.len_m * (self.mass * nw[i] * nw[j] + self.rotary * nt[i] * nt[j]);
                }
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_element(len_m: f64) -> TimoshenkoElement {
        let r = crate::Track::paper().rail;
        TimoshenkoElement {
            len_m,
            bending: r.e * r.i,
            shear: r.kappa * r.mu * r.s,
            mass: r.m,
            rotary: r.rho * r.i,
        }
    }

    #[test]
    fn closed_form_stiffness_is_the_strain_energy_of_the_shape_functions() {
        for l in [0.01, 0.05, 0.3, 2.0] {
            let e = paper_element(l);
            let (a, b) = (e.stiffness(), e.stiffness_by_quadrature());
            let scale = a[1][1].abs().max(a[0][0].abs() * l * l);
            for i in 0..4 {
                for j in 0..4 {
                    let s =
                        scale / if i % 2 == 0 { l } else { 1.0 } / if j % 2 == 0 { l } else { 1.0 };
                    assert!((a[i][j] - b[i][j]).abs() < 1e-10 * s, "L={l} ({i},{j})");
                }
            }
        }
    }

    #[test]
    fn shape_functions_are_static_solutions_with_the_right_nodal_values() {
        let e = paper_element(0.07);
        let (ei, ks) = (e.bending, e.shear);
        let w0 = e.shape_w(0.0);
        let w1 = e.shape_w(1.0);
        let t0 = e.shape_theta(0.0);
        let t1 = e.shape_theta(1.0);
        let unit = |k: usize| std::array::from_fn::<f64, 4, _>(|i| f64::from(u8::from(i == k)));
        for k in 0..4 {
            let expect = unit(k);
            assert!((w0[k] - expect[0]).abs() < 1e-14);
            assert!((t0[k] - expect[1]).abs() < 1e-14);
            assert!((w1[k] - expect[2]).abs() < 1e-14);
            assert!((t1[k] - expect[3]).abs() < 1e-14);
        }
        // constant shear strain and E I theta'' + kappa mu S gamma = 0 (theta'' constant)
        for xi in [0.0, 0.3, 0.8] {
            let (dw, th) = (e.shape_w_dx(xi), e.shape_theta(xi));
            let (dw0, th0) = (e.shape_w_dx(0.5), e.shape_theta(0.5));
            let h = 1e-4;
            let (tp, tm) = (e.shape_theta_dx(xi + h), e.shape_theta_dx(xi - h));
            for k in 0..4 {
                let g = dw[k] - th[k];
                assert!((g - (dw0[k] - th0[k])).abs() < 1e-9 * (1.0 + g.abs()));
                let t2 = (tp[k] - tm[k]) / (2.0 * h * e.len_m);
                assert!((ei * t2 + ks * g).abs() < 1e-5 * ks * (g.abs() + 1e-3));
            }
        }
    }

    #[test]
    fn rigid_modes_are_stress_free_and_mass_is_the_rail_mass() {
        let e = paper_element(0.05);
        let k = e.stiffness();
        let l = e.len_m;
        for u in [[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, l, 1.0]] {
            for row in &k {
                let f: f64 = row.iter().zip(u).map(|(a, b)| a * b).sum();
                assert!(f.abs() < 1e-6 * k[0][0] * l, "{f}");
            }
        }
        let m = e.mass_matrix();
        let t = [1.0, 0.0, 1.0, 0.0];
        let total: f64 = (0..4)
            .flat_map(|i| (0..4).map(move |j| (i, j)))
            .map(|(i, j)| t[i] * m[i][j] * t[j])
            .sum();
        assert!((total - e.mass * l).abs() < 1e-12 * e.mass * l);
    }

    #[test]
    fn clamped_response_is_the_fixed_fixed_beam_deflection() {
        // Reciprocal and symmetric in general; Euler-Bernoulli limit P a^3 b^3 / (3 E I L^3) (Roark).
        let mut e = paper_element(0.4);
        let g = e.clamped_response(0.3, 0.7);
        assert!(
            (g - e.clamped_response(0.7, 0.3)).abs() < 1e-12 * g.abs(),
            "reciprocity"
        );
        assert!(
            (e.clamped_response(0.25, 0.25) - e.clamped_response(0.75, 0.75)).abs()
                < 1e-12 * g.abs()
        );
        assert_eq!(e.clamped_response(0.0, 0.5), 0.0);
        assert!(e.clamped_response(0.5, 1.0).abs() < 1e-20);
        e.shear = 1e30;
        let (l, a): (f64, f64) = (0.4, 0.3 * 0.4);
        let b = l - a;
        let euler = a.powi(3) * b.powi(3) / (3.0 * e.bending * l.powi(3));
        let got = e.clamped_response(0.3, 0.3);
        assert!((got - euler).abs() < 1e-9 * euler, "{got} vs {euler}");
    }

    #[test]
    fn euler_bernoulli_limit() {
        let mut e = paper_element(0.5);
        e.shear = 1e30;
        let k = e.stiffness();
        let c = e.bending / 0.125;
        assert!((k[0][0] - 12.0 * c).abs() < 1e-9 * c);
        assert!((k[1][3] - 2.0 * c * 0.25).abs() < 1e-9 * c);
    }
}
