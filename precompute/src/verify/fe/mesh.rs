//! Finite track mesh: rail nodes, sleeper supports, degree-of-freedom numbering and assembly of K, M, C.
//!
//! The rail runs from `x = 0` (sleeper 0) to `x = n_bays d` (sleeper
//! `n_bays`), sleeper `j` at `x = j d` as in the periodic solver. Each bay
//! has `elements_per_bay` equal Timoshenko elements, so every sleeper is a
//! rail node. Rail node `k` carries `[w, theta]`; after it, a sleeper node
//! carries its support's own degrees of freedom `[x, z, alpha, v, v1]`
//! (those of absent layers are left out, exactly as the track parameters
//! say). The support is assembled here from its spring–dashpot elements,
//! independently of [`crate::model::support`]: each element acts on a linear
//! combination of degrees of freedom (pad longitudinal `h theta - x + h1
//! alpha`, vertical `w - z`, rotational `theta - alpha`; ballast `kl` on
//! `x`, `k_beta` on `alpha`, `kb` on `z - v`; subgrade `ks, cs` on `v`, the
//! Maxwell spring `ks1` on `v - v1` and its dashpot `cs1` on `v1`).
//!
//! Optional end absorbers: in the `absorber_bays` (margin) bays at each end
//! the rail may get an extra mass-proportional viscous damping
//! `alpha(s) M_e` (dashpots to ground on the rail's translation and
//! rotation, per element), growing as `alpha_max s^2` with the normalised
//! depth `s` into the margin. See [`super::FeConfig`] for why they are off
//! by default (track length, not damping, keeps reflections out).

use super::element::TimoshenkoElement;
use crate::model::track::Track;

/// A symmetric matrix under assembly: `(row, col, value)` triplets, duplicates summed later.
pub(crate) type Triplets = Vec<(usize, usize, f64)>;

/// One spring–dashpot acting on the elongation `sum_j b_j q_j` (global degrees of freedom).
#[derive(Debug, Clone)]
struct SpringDashpot {
    terms: Vec<(usize, f64)>,
    k: f64,
    c: f64,
}

/// The finite track: numbering and the assembled stiffness, mass and damping.
#[derive(Debug, Clone)]
pub(crate) struct Mesh {
    /// The (uniform) rail element.
    pub elem: TimoshenkoElement,
    /// Number of rail elements.
    pub n_elements: usize,
    /// Sleeper spacing, m.
    pub bay_m: f64,
    /// Total number of degrees of freedom.
    pub n_dofs: usize,
    /// Global index of `w` of every rail node (`theta` is the next one).
    pub rail_dof: Vec<usize>,
    /// Stiffness `K`.
    pub k: Triplets,
    /// Mass `M`.
    pub m: Triplets,
    /// Viscous damping `C` (supports and end absorbers).
    pub c: Triplets,
}

/// Geometry and absorber settings of a mesh (validated by the caller).
#[derive(Debug, Clone, Copy)]
pub(crate) struct MeshSpec {
    pub n_bays: usize,
    pub elements_per_bay: usize,
    pub absorber_bays: usize,
    pub absorber_rate_per_s: f64,
}

impl Mesh {
    pub fn new(track: &Track, spec: &MeshSpec) -> Self {
        let r = &track.rail;
        let s = &track.support;
        let bay_m = s.d;
        let epb = spec.elements_per_bay;
        let n_elements = spec.n_bays * epb;
        let elem = TimoshenkoElement {
            len_m: bay_m / epb as f64,
            bending: r.e * r.i,
            shear: r.kappa * r.mu * r.s,
            mass: r.m,
            rotary: r.rho * r.i,
        };
        // Numbering: node k -> [w, theta], then the support block if k is a sleeper node.
        let mut n_dofs = 0;
        let mut rail_dof = Vec::with_capacity(n_elements + 1);
        let mut support_mass = Vec::new();
        let mut elements = Vec::new();
        for node in 0..=n_elements {
            let w = n_dofs;
            let th = w + 1;
            n_dofs += 2;
            rail_dof.push(w);
            if node % epb != 0 {
                continue;
            }
            let mut add = |mass: f64, n_dofs: &mut usize| {
                support_mass.push((*n_dofs, mass));
                *n_dofs += 1;
                *n_dofs - 1
            };
            let pad = &s.pad;
            let h = r.h;
            let mut push = |terms: &[(usize, f64)], k: f64, c: f64| {
                if k != 0.0 || c != 0.0 {
                    elements.push(SpringDashpot {
                        terms: terms.to_vec(),
                        k,
                        c,
                    });
                }
            };
            // A sleeper without a ballast rests on rigid ground, which holds it:
            // the pad on rigid ground (as in `SupportModel`).
            match s.sleeper.as_ref().filter(|_| s.ballast.is_some()) {
                None => {
                    push(&[(th, h)], pad.kx, pad.cx);
                    push(&[(w, 1.0)], pad.kr, pad.cr);
                    push(&[(th, 1.0)], pad.k_alpha, pad.c_alpha);
                }
                Some(sl) => {
                    let x = add(sl.ms, &mut n_dofs);
                    let z = add(sl.ms, &mut n_dofs);
                    let alpha = add(sl.js, &mut n_dofs);
                    push(&[(th, h), (x, -1.0), (alpha, sl.h1)], pad.kx, pad.cx);
                    push(&[(w, 1.0), (z, -1.0)], pad.kr, pad.cr);
                    push(&[(th, 1.0), (alpha, -1.0)], pad.k_alpha, pad.c_alpha);
                    if let Some(b) = &s.ballast {
                        push(&[(x, 1.0)], b.kl, b.cl);
                        push(&[(alpha, 1.0)], b.k_beta, b.c_beta);
                        match &s.subgrade {
                            None => push(&[(z, 1.0)], b.kb, b.cb),
                            Some(g) => {
                                let v = add(b.mb, &mut n_dofs);
                                push(&[(z, 1.0), (v, -1.0)], b.kb, b.cb);
                                push(&[(v, 1.0)], g.ks, g.cs);
                                if g.ks1 > 0.0 {
                                    let v1 = add(0.0, &mut n_dofs);
                                    push(&[(v, 1.0), (v1, -1.0)], g.ks1, 0.0);
                                    push(&[(v1, 1.0)], 0.0, g.cs1);
                                }
                            }
                        }
                    }
                }
            }
        }

        let mut k = Triplets::new();
        let mut m = Triplets::new();
        let mut c = Triplets::new();
        // Rail elements.
        let ke = elem.stiffness();
        let me = elem.mass_matrix();
        let length = n_elements as f64 * elem.len_m;
        let l_abs = spec.absorber_bays as f64 * bay_m;
        for e in 0..n_elements {
            let d = element_dofs(&rail_dof, e);
            let xc = (e as f64 + 0.5) * elem.len_m;
            let depth = if l_abs > 0.0 {
                ((l_abs - xc).max(xc - (length - l_abs)).max(0.0) / l_abs).min(1.0)
            } else {
                0.0
            };
            let alpha = spec.absorber_rate_per_s * depth * depth;
            for i in 0..4 {
                for j in 0..4 {
                    k.push((d[i], d[j], ke[i][j]));
                    m.push((d[i], d[j], me[i][j]));
                    if alpha > 0.0 {
                        c.push((d[i], d[j], alpha * me[i][j]));
                    }
                }
            }
        }
        // Supports.
        for (dof, mass) in support_mass {
            if mass != 0.0 {
                m.push((dof, dof, mass));
            }
        }
        for el in &elements {
            for &(i, bi) in &el.terms {
                for &(j, bj) in &el.terms {
                    if el.k != 0.0 {
                        k.push((i, j, el.k * bi * bj));
                    }
                    if el.c != 0.0 {
                        c.push((i, j, el.c * bi * bj));
                    }
                }
            }
        }
        Mesh {
            elem,
            n_elements,
            bay_m,
            n_dofs,
            rail_dof,
            k,
            m,
            c,
        }
    }

    /// Rail length, m.
    pub fn length_m(&self) -> f64 {
        self.n_elements as f64 * self.elem.len_m
    }

    /// Element under position `x_m` and the local coordinate `xi` in `[0, 1]` (`None` off the rail).
    pub fn locate(&self, x_m: f64) -> Option<(usize, f64)> {
        if !x_m.is_finite() || x_m < 0.0 || x_m > self.length_m() {
            return None;
        }
        let s = x_m / self.elem.len_m;
        let e = (s.floor() as usize).min(self.n_elements - 1);
        Some((e, (s - e as f64).clamp(0.0, 1.0)))
    }

    /// The four global degrees of freedom of rail element `e`.
    pub fn element_dofs(&self, e: usize) -> [usize; 4] {
        element_dofs(&self.rail_dof, e)
    }

    /// The four global degrees of freedom of the element under `x_m` and its `w` shape functions there.
    pub fn weights(&self, x_m: f64) -> Option<([usize; 4], [f64; 4])> {
        let (e, xi) = self.locate(x_m)?;
        Some((element_dofs(&self.rail_dof, e), self.elem.shape_w(xi)))
    }
}

fn element_dofs(rail_dof: &[usize], e: usize) -> [usize; 4] {
    let (a, b) = (rail_dof[e], rail_dof[e + 1]);
    [a, a + 1, b, b + 1]
}
