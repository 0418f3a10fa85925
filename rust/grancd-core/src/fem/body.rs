//! One finite-element body = one particle (docs/method.md#elements).
//!
//! A [`Body`] holds the reference data of its elements, its current positions `q` and velocities
//! `v` (flat vectors of length 2n, node-major `(x0, y0, x1, y1, …)`), its mass, and assembles the
//! internal force, the tangent stiffness (into a sparsity pattern shared by all bodies of the same
//! mesh connectivity, see [`Topology`]), energies, stresses, areas and momenta.
//!
//! All assembly functions take the positions explicitly, so a time integrator can evaluate trial
//! configurations without touching the body's state.
//!
//! # Element kinds
//! - [`ElementKind::T3`]: plain constant-strain triangle (the paper's discretisation, default).
//! - [`ElementKind::AveragedNodalJ`]: the 2D T3 analogue of Bonet & Burton (1998). With reference
//!   element areas A_e and current Jacobians J_e, the nodal Jacobian is the patch average
//!   J_a = Σ_{e∋a} A_e J_e / V_a with V_a = Σ_{e∋a} A_e (current over reference patch area), the
//!   element value is J̄_e = (1/3) Σ_{a∈e} J_a, and the element deformation gradient is
//!   F̄_e = (J̄_e/J_e)^{1/2} F_e (so det F̄_e = J̄_e). The energy E(q) = Σ_e A_e Ψ(F̄_e) is a function
//!   of q alone, and f_int = ∂E/∂q, K = ∂²E/∂q² exactly:
//!   - with P̃_e = ∂Ψ̄/∂F|_J̄ and p_e = ∂Ψ̄/∂J̄, regrouping the sums over nodes gives
//!     f_int = Σ_e A_e (P̃_e + p̄_e C_e) : ∂F_e/∂q, where C_e = ∂J_e/∂F_e (cofactor),
//!     p̂_a = Σ_{e∋a} A_e p_e / V_a (nodal average of p) and p̄_e = (1/3) Σ_{a∈e} p̂_a;
//!   - K = Σ_e A_e [Gᵀ(Ã_e + p̄_e H)G + Gᵀ b_e d_eᵀ + d_e b_eᵀ G + c_e d_e d_eᵀ], with Ã, b, c the
//!     second partials of Ψ̄ (see [`element::averaged_j_point`]), H = ∂²J/∂F² (constant in 2D)
//!     and d_e = ∂J̄_e/∂q = Σ_f w_ef A_f C_f : ∂F_f/∂q, w_ef = (1/3) Σ_{a∈e∩f} 1/V_a.
//!
//!   d_e reaches every node of every element that shares a node with e, so the stiffness of this
//!   kind has a wider pattern (the "stencil" of e) than plain T3.

use super::cholesky::{FactorVariant, SymbolicFactor};
use super::element::{self, ReferenceTriangle};
use super::mesh::{polygon_area, Mesh};
use crate::error::{GrancdError, Result};
use crate::material::{CauchyStress, NeoHookean};
use crate::simd::wide_dispatch;
use nalgebra::{Matrix2, Matrix4};
use std::sync::Arc;

/// Which finite element formulation a body uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ElementKind {
    /// Plain linear triangle, one-point (exact) integration.
    #[default]
    T3,
    /// T3 with the volumetric response driven by the averaged nodal Jacobian (anti-locking).
    AveragedNodalJ,
}

/// Which mass matrix a body uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MassKind {
    /// Row-sum lumped: ρA_e/3 to each node of each element (default).
    #[default]
    Lumped,
    /// Consistent: (ρA_e/12)[[2,1,1],[1,2,1],[1,1,2]] ⊗ I2.
    Consistent,
}

/// Construction options of a [`Body`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyOptions {
    pub element: ElementKind,
    pub mass: MassKind,
}

/// Index of local pair (r, c), r ≤ c, in the packed upper triangle of an m×m matrix.
#[inline]
fn packed_upper(m: usize, r: usize, c: usize) -> usize {
    r * m - r * (r + 1) / 2 + c
}

/// Element stencils of the averaged-nodal-J kind (connectivity only).
#[derive(Debug)]
struct Stencils {
    /// Per element e, `nodes[node_ptr[e]..node_ptr[e+1]]` = sorted nodes reached by ∂J̄_e/∂q.
    node_ptr: Vec<usize>,
    nodes: Vec<usize>,
    /// Position of the element's own three nodes in its stencil.
    own_pos: Vec<[usize; 3]>,
    /// Per element e, `patch_elem[patch_ptr[e]..patch_ptr[e+1]]` = elements sharing a node with e
    /// (e included), with the positions of their nodes in e's stencil.
    patch_ptr: Vec<usize>,
    patch_elem: Vec<usize>,
    patch_pos: Vec<[usize; 3]>,
    /// Per element, slots of the packed upper triangle of the 2s×2s stencil matrix.
    slot_ptr: Vec<usize>,
    slots: Vec<usize>,
}

/// Connectivity-dependent data, shared (`Arc`) by every body whose mesh has the same triangles
/// and boundary: the sparsity pattern with its symbolic Cholesky analysis, and the scatter maps of
/// the element matrices into it.
#[derive(Debug)]
pub struct Topology {
    kind: ElementKind,
    n_nodes: usize,
    triangles: Vec<[usize; 3]>,
    boundary: Vec<usize>,
    symbolic: Arc<SymbolicFactor>,
    /// The pattern analysed with the boundary DOFs last (for the boundary compliance).
    compliance_symbolic: Arc<SymbolicFactor>,
    /// Per element, slots of its 6×6 block, packed upper (local r ≤ c).
    element_slots: Vec<[usize; 21]>,
    /// node → elements containing it (CSR).
    node_elem_ptr: Vec<usize>,
    node_elem: Vec<usize>,
    stencils: Option<Stencils>,
}

#[inline]
fn local_dof(t: &[usize; 3], r: usize) -> usize {
    2 * t[r / 2] + r % 2
}

impl Topology {
    /// Build the pattern, its symbolic factorisation and the scatter maps for `mesh`.
    pub fn new(mesh: &Mesh, kind: ElementKind) -> Result<Arc<Topology>> {
        let n_nodes = mesh.n_nodes();
        let tris = mesh.triangles();
        let mut node_elem_ptr = vec![0usize; n_nodes + 1];
        for t in tris {
            for &a in t {
                node_elem_ptr[a + 1] += 1;
            }
        }
        for a in 0..n_nodes {
            node_elem_ptr[a + 1] += node_elem_ptr[a];
        }
        let mut fill = node_elem_ptr.clone();
        let mut node_elem = vec![0usize; node_elem_ptr[n_nodes]];
        for (e, t) in tris.iter().enumerate() {
            for &a in t {
                node_elem[fill[a]] = e;
                fill[a] += 1;
            }
        }

        // Stencils (averaged kind): union of the nodes of all elements sharing a node with e.
        let stencil_nodes: Option<Vec<Vec<usize>>> = match kind {
            ElementKind::T3 => None,
            ElementKind::AveragedNodalJ => Some(
                tris.iter()
                    .map(|t| {
                        let mut s: Vec<usize> = t
                            .iter()
                            .flat_map(|&a| &node_elem[node_elem_ptr[a]..node_elem_ptr[a + 1]])
                            .flat_map(|&f| tris[f])
                            .collect();
                        s.sort_unstable();
                        s.dedup();
                        s
                    })
                    .collect(),
            ),
        };

        let n = 2 * n_nodes;
        let boundary_dofs: Vec<usize> = mesh
            .boundary()
            .iter()
            .flat_map(|&b| [2 * b, 2 * b + 1])
            .collect();
        let symbolic = match &stencil_nodes {
            None => SymbolicFactor::from_entries(
                n,
                tris.iter().flat_map(|t| {
                    (0..6)
                        .flat_map(move |r| (r..6).map(move |c| (local_dof(t, r), local_dof(t, c))))
                }),
            )?,
            Some(sn) => SymbolicFactor::from_entries(
                n,
                sn.iter().flat_map(|s| {
                    let m = 2 * s.len();
                    (0..m).flat_map(move |r| {
                        (r..m).map(move |c| (2 * s[r / 2] + r % 2, 2 * s[c / 2] + c % 2))
                    })
                }),
            )?,
        };
        // Solves, two per particle and Newton iteration, are the hot loop of a contact step:
        // ordered by nodes they run over 2 × 2 blocks.
        let symbolic = symbolic.with_variant(FactorVariant::NodePaired)?;
        // The same pattern with the boundary DOFs eliminated last: the trailing block of its
        // factor gives the boundary compliance without solves, but its dense trailing block
        // makes solves about 3x dearer than with the plain fill-reducing ordering, so solves use
        // the latter and this one is factorised only when a compliance is needed.
        let compliance_symbolic = symbolic.with_ordering(FactorVariant::Auto, &boundary_dofs)?;
        let slot = |r: usize, c: usize| -> usize {
            symbolic
                .slot(r, c)
                .expect("pattern built from these entries contains them")
        };
        let element_slots = tris
            .iter()
            .map(|t| {
                let mut s = [0usize; 21];
                for r in 0..6 {
                    for c in r..6 {
                        s[packed_upper(6, r, c)] = slot(local_dof(t, r), local_dof(t, c));
                    }
                }
                s
            })
            .collect();

        let stencils = stencil_nodes.map(|sn| {
            let mut st = Stencils {
                node_ptr: vec![0],
                nodes: Vec::new(),
                own_pos: Vec::new(),
                patch_ptr: vec![0],
                patch_elem: Vec::new(),
                patch_pos: Vec::new(),
                slot_ptr: vec![0],
                slots: Vec::new(),
            };
            for (e, s) in sn.iter().enumerate() {
                let pos = |a: usize| s.binary_search(&a).expect("stencil contains patch nodes");
                st.nodes.extend_from_slice(s);
                st.node_ptr.push(st.nodes.len());
                let t = tris[e];
                st.own_pos.push([pos(t[0]), pos(t[1]), pos(t[2])]);
                let mut patch: Vec<usize> = t
                    .iter()
                    .flat_map(|&a| {
                        node_elem[node_elem_ptr[a]..node_elem_ptr[a + 1]]
                            .iter()
                            .copied()
                    })
                    .collect();
                patch.sort_unstable();
                patch.dedup();
                for f in patch {
                    let tf = tris[f];
                    st.patch_elem.push(f);
                    st.patch_pos.push([pos(tf[0]), pos(tf[1]), pos(tf[2])]);
                }
                st.patch_ptr.push(st.patch_elem.len());
                let m = 2 * s.len();
                for r in 0..m {
                    for c in r..m {
                        st.slots
                            .push(slot(2 * s[r / 2] + r % 2, 2 * s[c / 2] + c % 2));
                    }
                }
                st.slot_ptr.push(st.slots.len());
            }
            st
        });

        Ok(Arc::new(Topology {
            kind,
            n_nodes,
            triangles: tris.to_vec(),
            boundary: mesh.boundary().to_vec(),
            symbolic: Arc::new(symbolic),
            compliance_symbolic: Arc::new(compliance_symbolic),
            element_slots,
            node_elem_ptr,
            node_elem,
            stencils,
        }))
    }

    pub fn element_kind(&self) -> ElementKind {
        self.kind
    }
    /// The sparsity pattern of the stiffness / iteration matrix with its symbolic factorisation.
    pub fn symbolic(&self) -> &Arc<SymbolicFactor> {
        &self.symbolic
    }
    /// Whether `mesh` has exactly the connectivity this topology was built for.
    pub fn matches(&self, mesh: &Mesh) -> bool {
        mesh.n_nodes() == self.n_nodes
            && mesh.triangles() == self.triangles.as_slice()
            && mesh.boundary() == self.boundary.as_slice()
    }
    fn elements_of_node(&self, a: usize) -> &[usize] {
        &self.node_elem[self.node_elem_ptr[a]..self.node_elem_ptr[a + 1]]
    }
}

/// One particle: reference mesh, material, mass, current state.
#[derive(Debug, Clone)]
pub struct Body {
    topology: Arc<Topology>,
    mesh: Mesh,
    elements: Vec<ReferenceTriangle>,
    material: NeoHookean,
    density: f64,
    mass_kind: MassKind,
    /// Lumped mass per DOF (always available: diagnostics and the lumped option).
    lumped_mass: Vec<f64>,
    /// Consistent mass in the pattern's slots (consistent option only).
    consistent_mass: Option<Vec<f64>>,
    /// Reference patch area V_a = Σ_{e∋a} A_e of every node.
    patch_area: Vec<f64>,
    /// Averaged kind: w_ef = (1/3) Σ_{a∈e∩f} 1/V_a, aligned with the topology's patch lists.
    patch_weight: Vec<f64>,
    q: Vec<f64>,
    v: Vec<f64>,
}

fn check_j_min(j_min: f64) -> Result<()> {
    if j_min.is_finite() && (0.0..1.0).contains(&j_min) {
        Ok(())
    } else {
        Err(GrancdError::invalid_parameter(
            "j_min",
            j_min,
            "0 <= j_min < 1",
        ))
    }
}

fn inverted(element: usize, jacobian: f64) -> GrancdError {
    GrancdError::ElementInverted {
        step: None,
        particle: None,
        element: Some(element),
        jacobian,
    }
}

/// Per-element state of the averaged kind at one configuration.
struct AveragedState {
    f: Vec<Matrix2<f64>>,
    points: Vec<element::AveragedJPoint>,
    /// p̄_e = mean over the element's nodes of the nodal average of ∂Ψ̄/∂J̄.
    pressure_bar: Vec<f64>,
    jbar: Vec<f64>,
}

impl Body {
    /// A body with its own (new) [`Topology`]. Positions start at the reference configuration,
    /// velocities at zero.
    pub fn new(
        mesh: Mesh,
        material: NeoHookean,
        density: f64,
        options: BodyOptions,
    ) -> Result<Body> {
        let topology = Topology::new(&mesh, options.element)?;
        Body::with_topology(topology, mesh, material, density, options.mass)
    }

    /// A body sharing an existing [`Topology`] (same connectivity, e.g. a scaled and rotated
    /// instance of a template mesh): the sparsity pattern and symbolic factorisation are reused.
    pub fn with_topology(
        topology: Arc<Topology>,
        mesh: Mesh,
        material: NeoHookean,
        density: f64,
        mass_kind: MassKind,
    ) -> Result<Body> {
        if !topology.matches(&mesh) {
            return Err(GrancdError::InvalidInput(
                "mesh connectivity differs from the shared topology".into(),
            ));
        }
        if !(density.is_finite() && density > 0.0) {
            return Err(GrancdError::invalid_parameter(
                "density",
                density,
                "0 < density < inf (kg/m^3)",
            ));
        }
        let elements = mesh
            .triangles()
            .iter()
            .map(|t| {
                let x = [mesh.nodes()[t[0]], mesh.nodes()[t[1]], mesh.nodes()[t[2]]];
                element::reference_triangle(x)
            })
            .collect::<Result<Vec<_>>>()?;
        let n = mesh.n_dofs();
        let mut lumped_mass = vec![0.0; n];
        let mut patch_area = vec![0.0; mesh.n_nodes()];
        for (t, tri) in mesh.triangles().iter().zip(&elements) {
            let m = element::lumped_nodal_mass(density, tri);
            for &a in t {
                lumped_mass[2 * a] += m;
                lumped_mass[2 * a + 1] += m;
                patch_area[a] += tri.area;
            }
        }
        let consistent_mass = match mass_kind {
            MassKind::Lumped => None,
            MassKind::Consistent => {
                let mut vals = vec![0.0; topology.symbolic.nnz()];
                for (e, tri) in elements.iter().enumerate() {
                    let me = element::consistent_mass(density, tri);
                    let t = &topology.triangles[e];
                    for a in 0..3 {
                        for b in 0..3 {
                            for i in 0..2 {
                                let (r, c) = (2 * t[a] + i, 2 * t[b] + i);
                                // each unordered off-diagonal pair is visited twice
                                if r <= c {
                                    let s = topology.symbolic.slot(r, c).expect("element pair");
                                    vals[s] += me[(a, b)];
                                }
                            }
                        }
                    }
                }
                Some(vals)
            }
        };
        let patch_weight = match &topology.stencils {
            None => Vec::new(),
            Some(st) => {
                let mut w = Vec::with_capacity(st.patch_elem.len());
                for (e, te) in topology.triangles.iter().enumerate() {
                    for &f in &st.patch_elem[st.patch_ptr[e]..st.patch_ptr[e + 1]] {
                        let tf = &topology.triangles[f];
                        let s: f64 = te
                            .iter()
                            .filter(|a| tf.contains(a))
                            .map(|&a| 1.0 / patch_area[a])
                            .sum();
                        w.push(s / 3.0);
                    }
                }
                w
            }
        };
        let q = mesh.positions();
        Ok(Body {
            topology,
            elements,
            material,
            density,
            mass_kind,
            lumped_mass,
            consistent_mass,
            patch_area,
            patch_weight,
            v: vec![0.0; n],
            q,
            mesh,
        })
    }

    pub fn topology(&self) -> &Arc<Topology> {
        &self.topology
    }
    /// Shared sparsity pattern + symbolic factorisation of this body's matrices.
    pub fn symbolic(&self) -> &Arc<SymbolicFactor> {
        &self.topology.symbolic
    }
    /// The same pattern analysed with the boundary DOFs eliminated last, in boundary order.
    pub fn compliance_symbolic(&self) -> &Arc<SymbolicFactor> {
        &self.topology.compliance_symbolic
    }
    /// Reference mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }
    pub fn reference_elements(&self) -> &[ReferenceTriangle] {
        &self.elements
    }
    pub fn material(&self) -> &NeoHookean {
        &self.material
    }
    pub fn density(&self) -> f64 {
        self.density
    }
    pub fn element_kind(&self) -> ElementKind {
        self.topology.kind
    }
    pub fn mass_kind(&self) -> MassKind {
        self.mass_kind
    }
    pub fn n_dofs(&self) -> usize {
        self.q.len()
    }
    /// Boundary node list (ccw); boundary node k owns boundary DOFs 2k, 2k+1.
    pub fn boundary(&self) -> &[usize] {
        self.mesh.boundary()
    }
    /// Current positions (flat, node-major).
    pub fn q(&self) -> &[f64] {
        &self.q
    }
    /// Current velocities (flat, node-major).
    pub fn v(&self) -> &[f64] {
        &self.v
    }

    fn check_len(&self, name: &str, x: &[f64]) -> Result<()> {
        if x.len() == self.n_dofs() {
            Ok(())
        } else {
            Err(GrancdError::InvalidInput(format!(
                "{name} has length {}, expected {}",
                x.len(),
                self.n_dofs()
            )))
        }
    }

    pub fn set_positions(&mut self, q: &[f64]) -> Result<()> {
        self.check_len("positions", q)?;
        if q.iter().any(|x| !x.is_finite()) {
            return Err(GrancdError::InvalidInput("non-finite positions".into()));
        }
        self.q.copy_from_slice(q);
        Ok(())
    }
    pub fn set_velocities(&mut self, v: &[f64]) -> Result<()> {
        self.check_len("velocities", v)?;
        if v.iter().any(|x| !x.is_finite()) {
            return Err(GrancdError::InvalidInput("non-finite velocities".into()));
        }
        self.v.copy_from_slice(v);
        Ok(())
    }

    /// Current positions of the three nodes of element `e`.
    #[inline]
    fn element_positions(&self, q: &[f64], e: usize) -> [[f64; 2]; 3] {
        let t = &self.topology.triangles[e];
        [
            [q[2 * t[0]], q[2 * t[0] + 1]],
            [q[2 * t[1]], q[2 * t[1] + 1]],
            [q[2 * t[2]], q[2 * t[2] + 1]],
        ]
    }

    /// Deformation gradient of every element at positions `q`.
    pub fn deformation_gradients(&self, q: &[f64]) -> Result<Vec<Matrix2<f64>>> {
        self.check_len("positions", q)?;
        Ok((0..self.elements.len())
            .map(|e| {
                element::deformation_gradient(&self.elements[e], &self.element_positions(q, e))
            })
            .collect())
    }

    /// [`Body::deformation_gradients`] into `out` (resized to the element count), reusing its
    /// allocation.
    pub fn deformation_gradients_into(&self, q: &[f64], out: &mut Vec<Matrix2<f64>>) -> Result<()> {
        self.check_len("positions", q)?;
        out.clear();
        out.extend((0..self.elements.len()).map(|e| {
            element::deformation_gradient(&self.elements[e], &self.element_positions(q, e))
        }));
        Ok(())
    }

    /// Largest entry of F(q) − F_ref over all elements, for the reference gradients `reference`
    /// (one per element); infinite when `reference` is empty (no reference yet).
    pub fn max_deformation_change(&self, q: &[f64], reference: &[Matrix2<f64>]) -> Result<f64> {
        self.check_len("positions", q)?;
        if reference.len() != self.elements.len() {
            return Ok(f64::INFINITY);
        }
        Ok(reference.iter().enumerate().fold(0.0, |m, (e, f_ref)| {
            let f = element::deformation_gradient(&self.elements[e], &self.element_positions(q, e));
            crate::numeric::nan_max(m, (f - f_ref).amax())
        }))
    }

    /// J = det F of every element at `q` (raw values, possibly ≤ 0; no error).
    pub fn element_jacobians(&self, q: &[f64]) -> Result<Vec<f64>> {
        Ok(self
            .deformation_gradients(q)?
            .iter()
            .map(|f| f.determinant())
            .collect())
    }

    /// Smallest element J at `q` and the element where it occurs.
    pub fn min_jacobian(&self, q: &[f64]) -> Result<(usize, f64)> {
        let js = self.element_jacobians(q)?;
        Ok(js
            .iter()
            .copied()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |acc, (e, j)| if j < acc.1 { (e, j) } else { acc },
            ))
    }

    /// Gradients with J checked against `j_min`, naming the first offending element.
    fn checked_gradients(&self, q: &[f64], j_min: f64) -> Result<Vec<Matrix2<f64>>> {
        check_j_min(j_min)?;
        let fs = self.deformation_gradients(q)?;
        for (e, f) in fs.iter().enumerate() {
            let j = f.determinant();
            if !(j > j_min && j.is_finite()) {
                return Err(inverted(e, j));
            }
        }
        Ok(fs)
    }

    /// Averaged-J quantities at q (nodal averaging of J, then of the pressure).
    fn averaged_state(&self, q: &[f64], j_min: f64, with_tangent: bool) -> Result<AveragedState> {
        let fs = self.checked_gradients(q, j_min)?;
        let topo = &self.topology;
        let n_nodes = self.mesh.n_nodes();
        let mut nodal_j = vec![0.0; n_nodes];
        for (e, t) in topo.triangles.iter().enumerate() {
            let aj = self.elements[e].area * fs[e].determinant();
            for &a in t {
                nodal_j[a] += aj;
            }
        }
        for (j, area) in nodal_j.iter_mut().zip(&self.patch_area) {
            *j /= area;
        }
        let mut jbar = Vec::with_capacity(fs.len());
        let mut points = Vec::with_capacity(fs.len());
        for (e, t) in topo.triangles.iter().enumerate() {
            let jb = (nodal_j[t[0]] + nodal_j[t[1]] + nodal_j[t[2]]) / 3.0;
            jbar.push(jb);
            points.push(
                element::averaged_j_point(&self.material, &fs[e], jb, with_tangent).map_err(
                    |err| match err {
                        GrancdError::ElementInverted { jacobian, .. } => inverted(e, jacobian),
                        other => other,
                    },
                )?,
            );
        }
        let nodal_p: Vec<f64> = (0..n_nodes)
            .map(|a| {
                let s: f64 = topo
                    .elements_of_node(a)
                    .iter()
                    .map(|&e| self.elements[e].area * points[e].pressure)
                    .sum();
                s / self.patch_area[a]
            })
            .collect();
        let pressure_bar = topo
            .triangles
            .iter()
            .map(|t| (nodal_p[t[0]] + nodal_p[t[1]] + nodal_p[t[2]]) / 3.0)
            .collect();
        Ok(AveragedState {
            f: fs,
            points,
            pressure_bar,
            jbar,
        })
    }

    /// Internal force f_int(q) (length 2n). Errors with [`GrancdError::ElementInverted`] naming
    /// the element if any element has J ≤ `j_min` (0 ≤ j_min < 1).
    pub fn internal_force(&self, q: &[f64], j_min: f64, f: &mut [f64]) -> Result<()> {
        self.assemble(q, j_min, f, None)
    }

    /// Internal force and the upper triangle of the tangent stiffness K_T = ∂f_int/∂q in the slots
    /// of [`Body::symbolic`] (`k.len() == symbolic().nnz()`; overwritten).
    pub fn internal_force_and_tangent(
        &self,
        q: &[f64],
        j_min: f64,
        f: &mut [f64],
        k: &mut [f64],
    ) -> Result<()> {
        self.assemble(q, j_min, f, Some(k))
    }

    wide_dispatch! {
        fn assemble(
            &self,
            q: &[f64],
            j_min: f64,
            f: &mut [f64],
            k: Option<&mut [f64]>,
        ) -> Result<()> => (assemble_impl, assemble_avx2, assemble_avx512) {
            self.check_len("positions", q)?;
            self.check_len("force", f)?;
            if let Some(k) = &k {
                if k.len() != self.symbolic().nnz() {
                    return Err(GrancdError::InvalidInput(format!(
                        "stiffness buffer has {} entries, pattern has {}",
                        k.len(),
                        self.symbolic().nnz()
                    )));
                }
            }
            match self.topology.kind {
                ElementKind::T3 => self.assemble_t3(q, j_min, f, k),
                ElementKind::AveragedNodalJ => self.assemble_averaged(q, j_min, f, k),
            }
        }
    }

    #[inline(always)]
    fn assemble_t3(
        &self,
        q: &[f64],
        j_min: f64,
        f: &mut [f64],
        mut k: Option<&mut [f64]>,
    ) -> Result<()> {
        check_j_min(j_min)?;
        f.iter_mut().for_each(|x| *x = 0.0);
        if let Some(k) = k.as_deref_mut() {
            k.iter_mut().for_each(|x| *x = 0.0);
        }
        for (e, tri) in self.elements.iter().enumerate() {
            let fe = element::deformation_gradient(tri, &self.element_positions(q, e));
            let j = fe.determinant();
            if !(j > j_min && j.is_finite()) {
                return Err(inverted(e, j));
            }
            let t = &self.topology.triangles[e];
            let piola = match k.as_deref_mut() {
                None => self.material.piola(&fe).map_err(|_| inverted(e, j))?,
                Some(k) => {
                    let (p, a) = self
                        .material
                        .piola_and_tangent(&fe)
                        .map_err(|_| inverted(e, j))?;
                    let ke = element::stiffness(tri, &a);
                    let slots = &self.topology.element_slots[e];
                    for r in 0..6 {
                        for c in r..6 {
                            k[slots[packed_upper(6, r, c)]] += ke[(r, c)];
                        }
                    }
                    p
                }
            };
            let fl = element::internal_force(tri, &piola);
            for r in 0..6 {
                f[local_dof(t, r)] += fl[r];
            }
        }
        Ok(())
    }

    #[inline(always)]
    fn assemble_averaged(
        &self,
        q: &[f64],
        j_min: f64,
        f: &mut [f64],
        k: Option<&mut [f64]>,
    ) -> Result<()> {
        let st = self.averaged_state(q, j_min, k.is_some())?;
        let topo = &self.topology;
        f.iter_mut().for_each(|x| *x = 0.0);
        for (e, tri) in self.elements.iter().enumerate() {
            let p_eff =
                st.points[e].piola_at_fixed_jbar + element::cofactor(&st.f[e]) * st.pressure_bar[e];
            let fl = element::internal_force(tri, &p_eff);
            let t = &topo.triangles[e];
            for r in 0..6 {
                f[local_dof(t, r)] += fl[r];
            }
        }
        let Some(k) = k else { return Ok(()) };
        k.iter_mut().for_each(|x| *x = 0.0);
        let sten = topo
            .stencils
            .as_ref()
            .expect("averaged topology has stencils");
        let h = element::jacobian_hessian();
        // d_f^unit = A_f C_f : ∂F_f/∂q (6 local entries), reused by every stencil containing f.
        let dj: Vec<[f64; 6]> = self
            .elements
            .iter()
            .zip(&st.f)
            .map(|(tri, fe)| element::internal_force(tri, &element::cofactor(fe)))
            .collect();
        let mut kl: Vec<f64> = Vec::new();
        let mut d: Vec<f64> = Vec::new();
        for (e, tri) in self.elements.iter().enumerate() {
            let s = sten.node_ptr[e + 1] - sten.node_ptr[e];
            let m = 2 * s;
            kl.clear();
            kl.resize(m * m, 0.0);
            d.clear();
            d.resize(m, 0.0);
            let pt = &st.points[e];
            // d_e = ∂J̄_e/∂q over the stencil
            for idx in sten.patch_ptr[e]..sten.patch_ptr[e + 1] {
                let fel = sten.patch_elem[idx];
                let w = self.patch_weight[idx];
                let pos = sten.patch_pos[idx];
                for a in 0..3 {
                    for i in 0..2 {
                        d[2 * pos[a] + i] += w * dj[fel][2 * a + i];
                    }
                }
            }
            // own block: A_e Gᵀ(Ã + p̄ H)G
            let a_own: Matrix4<f64> = pt.tangent_ff + h * st.pressure_bar[e];
            let ke = element::stiffness(tri, &a_own);
            let own = sten.own_pos[e];
            let ldof = |r: usize| 2 * own[r / 2] + r % 2;
            for r in 0..6 {
                for c in 0..6 {
                    kl[ldof(r) * m + ldof(c)] += ke[(r, c)];
                }
            }
            // coupling through J̄: A_e [Gᵀ b dᵀ + d bᵀ G + c d dᵀ]
            let b = Matrix2::new(
                pt.tangent_fj[0],
                pt.tangent_fj[1],
                pt.tangent_fj[2],
                pt.tangent_fj[3],
            );
            let wb = element::internal_force(tri, &b);
            for (r, &wr) in wb.iter().enumerate() {
                let lr = ldof(r);
                for (c, &dc) in d.iter().enumerate() {
                    kl[lr * m + c] += wr * dc;
                    kl[c * m + lr] += dc * wr;
                }
            }
            let cc = tri.area * pt.tangent_jj;
            for r in 0..m {
                for c in 0..m {
                    kl[r * m + c] += cc * d[r] * d[c];
                }
            }
            let slots = &sten.slots[sten.slot_ptr[e]..sten.slot_ptr[e + 1]];
            for r in 0..m {
                for c in r..m {
                    k[slots[packed_upper(m, r, c)]] += kl[r * m + c];
                }
            }
        }
        Ok(())
    }

    /// Elastic energy Σ_e A_e Ψ_e at `q` (errors only if some J ≤ 0).
    pub fn elastic_energy(&self, q: &[f64]) -> Result<f64> {
        match self.topology.kind {
            ElementKind::T3 => {
                let fs = self.checked_gradients(q, 0.0)?;
                let mut w = 0.0;
                for (e, (tri, fe)) in self.elements.iter().zip(&fs).enumerate() {
                    let psi = self
                        .material
                        .energy(fe)
                        .map_err(|_| inverted(e, fe.determinant()))?;
                    w += element::element_energy(tri, psi);
                }
                Ok(w)
            }
            ElementKind::AveragedNodalJ => {
                let st = self.averaged_state(q, 0.0, false)?;
                Ok(self
                    .elements
                    .iter()
                    .zip(&st.points)
                    .map(|(tri, p)| element::element_energy(tri, p.energy))
                    .sum())
            }
        }
    }

    /// Cauchy stress of every element at `q`. For the averaged kind the in-plane stress is
    /// J⁻¹ (P̃ + p̄ C) Fᵀ (the stress that does work in the discrete virtual work) and
    /// σ33 = λ ln J̄ / J̄ (from F̄); both equal the plain values in homogeneous states.
    pub fn element_cauchy(&self, q: &[f64]) -> Result<Vec<CauchyStress>> {
        let piola = self.element_first_piola(q)?;
        let fs = self.deformation_gradients(q)?;
        // σ33 from the J that drives the volumetric response: J_e for T3, J̄_e when averaged
        let j_volumetric = match self.topology.kind {
            ElementKind::T3 => fs.iter().map(|f| f.determinant()).collect(),
            ElementKind::AveragedNodalJ => self.averaged_state(q, 0.0, false)?.jbar,
        };
        let lambda = self.material.lame_lambda();
        Ok(piola
            .iter()
            .zip(&fs)
            .zip(j_volumetric)
            .map(|((p, f), jv)| CauchyStress {
                in_plane: p * f.transpose() / f.determinant(),
                zz: lambda * jv.ln() / jv,
            })
            .collect())
    }

    /// First Piola–Kirchhoff stress of every element at `q`: P(F_e) for T3, the work-conjugate
    /// P̃_e + p̄_e C_e for the averaged kind (the element force is A_e P g_a in both cases).
    pub fn element_first_piola(&self, q: &[f64]) -> Result<Vec<Matrix2<f64>>> {
        match self.topology.kind {
            ElementKind::T3 => {
                let fs = self.checked_gradients(q, 0.0)?;
                fs.iter()
                    .enumerate()
                    .map(|(e, fe)| {
                        self.material
                            .piola(fe)
                            .map_err(|_| inverted(e, fe.determinant()))
                    })
                    .collect()
            }
            ElementKind::AveragedNodalJ => {
                let st = self.averaged_state(q, 0.0, false)?;
                Ok((0..self.elements.len())
                    .map(|e| {
                        st.points[e].piola_at_fixed_jbar
                            + element::cofactor(&st.f[e]) * st.pressure_bar[e]
                    })
                    .collect())
            }
        }
    }

    /// Deformed area Σ_e J_e A_e at `q`.
    pub fn deformed_area(&self, q: &[f64]) -> Result<f64> {
        Ok(self
            .element_jacobians(q)?
            .iter()
            .zip(&self.elements)
            .map(|(j, tri)| element::current_area(tri, *j))
            .sum())
    }

    /// Shoelace area of the deformed boundary polygon at `q` (equals [`Body::deformed_area`]).
    pub fn boundary_polygon_area(&self, q: &[f64]) -> Result<f64> {
        self.check_len("positions", q)?;
        Ok(polygon_area(
            self.boundary().iter().map(|&b| [q[2 * b], q[2 * b + 1]]),
        ))
    }

    /// Lumped mass per DOF (ρA_e/3 summed per node, repeated for x and y).
    pub fn lumped_mass(&self) -> &[f64] {
        &self.lumped_mass
    }

    /// Total mass ρ A0.
    pub fn total_mass(&self) -> f64 {
        self.lumped_mass.iter().step_by(2).sum()
    }

    /// out = M v with the body's mass matrix.
    pub fn mass_times(&self, v: &[f64], out: &mut [f64]) {
        match &self.consistent_mass {
            None => {
                for ((o, m), x) in out.iter_mut().zip(&self.lumped_mass).zip(v) {
                    *o = m * x;
                }
            }
            Some(vals) => self.symbolic().symmetric_matvec(vals, v, out),
        }
    }

    /// values += scale · M, in the pattern's slots (e.g. to form M + θ²h²K).
    pub fn add_mass_to(&self, values: &mut [f64], scale: f64) {
        match &self.consistent_mass {
            None => {
                let sym = self.symbolic();
                for (j, m) in self.lumped_mass.iter().enumerate() {
                    values[sym.diagonal_slot(j)] += scale * m;
                }
            }
            Some(vals) => {
                for (o, m) in values.iter_mut().zip(vals) {
                    *o += scale * m;
                }
            }
        }
    }

    /// Body force of a uniform acceleration field `g` (e.g. gravity): f_ext = M ĝ with ĝ the
    /// nodal vector (g, g, …). Exact for both mass kinds (rows of M sum to the lumped mass).
    pub fn body_force(&self, g: [f64; 2]) -> Vec<f64> {
        self.lumped_mass
            .iter()
            .enumerate()
            .map(|(i, m)| m * g[i % 2])
            .collect()
    }

    /// Kinetic energy ½ vᵀ M v.
    pub fn kinetic_energy(&self, v: &[f64]) -> f64 {
        let mut mv = vec![0.0; v.len()];
        self.mass_times(v, &mut mv);
        0.5 * mv.iter().zip(v).map(|(a, b)| a * b).sum::<f64>()
    }

    /// Linear momentum Σ (M v)_a.
    pub fn linear_momentum(&self, v: &[f64]) -> [f64; 2] {
        let mut mv = vec![0.0; v.len()];
        self.mass_times(v, &mut mv);
        [
            mv.iter().step_by(2).sum(),
            mv.iter().skip(1).step_by(2).sum(),
        ]
    }

    /// Angular momentum about the origin, Σ_a x_a × (M v)_a.
    pub fn angular_momentum(&self, q: &[f64], v: &[f64]) -> f64 {
        let mut mv = vec![0.0; v.len()];
        self.mass_times(v, &mut mv);
        (0..q.len() / 2)
            .map(|a| q[2 * a] * mv[2 * a + 1] - q[2 * a + 1] * mv[2 * a])
            .sum()
    }
}
