//! Particles built from shared mesh templates: every particle of a template gets the same
//! [`Topology`] (element slots, sparsity pattern and symbolic factorisation computed once),
//! and the element and mass options are read from their configuration spellings.

use std::sync::Arc;

use super::{Body, ElementKind, MassKind, Mesh, Topology};
use crate::error::{GrancdError, Result};
use crate::material::NeoHookean;

/// The connectivity of a mesh that several particles share.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MeshTemplate {
    pub triangles: Vec<[usize; 3]>,
    /// Boundary nodes, counter-clockwise.
    pub boundary: Vec<usize>,
}

impl ElementKind {
    /// The element kind spelled `name` (`material.element`).
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "t3" => Ok(ElementKind::T3),
            "averaged_nodal_j" => Ok(ElementKind::AveragedNodalJ),
            other => Err(GrancdError::invalid_parameter(
                "material.element",
                other,
                "\"t3\" or \"averaged_nodal_j\"",
            )),
        }
    }
}

impl MassKind {
    /// The mass kind spelled `name` (`material.mass`).
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "lumped" => Ok(MassKind::Lumped),
            "consistent" => Ok(MassKind::Consistent),
            other => Err(GrancdError::invalid_parameter(
                "material.mass",
                other,
                "\"lumped\" or \"consistent\"",
            )),
        }
    }
}

/// One body per `(template index, reference nodes)` of `particles`, all of one material,
/// density, element and mass kind; errors name the particle (or the template index).
pub fn bodies_from_templates(
    templates: &[MeshTemplate],
    particles: Vec<(usize, Vec<[f64; 2]>)>,
    material: NeoHookean,
    rho: f64,
    element: ElementKind,
    mass: MassKind,
) -> Result<Vec<Body>> {
    if !(rho.is_finite() && rho > 0.0) {
        return Err(GrancdError::invalid_parameter(
            "material.rho",
            rho,
            "0 < rho (kg/m³), finite",
        ));
    }
    let mut topologies: Vec<Option<Arc<Topology>>> = vec![None; templates.len()];
    let mut bodies = Vec::with_capacity(particles.len());
    for (p, (template, nodes)) in particles.into_iter().enumerate() {
        let t = templates.get(template).ok_or_else(|| {
            GrancdError::InvalidInput(format!(
                "particle {p}: template index {template} out of range (allowed: < {})",
                templates.len()
            ))
        })?;
        let mesh = Mesh::new(nodes, t.triangles.clone(), t.boundary.clone())
            .map_err(|e| GrancdError::InvalidInput(format!("particle {p}: {e}")))?;
        let topology = match &topologies[template] {
            Some(shared) => shared.clone(),
            None => {
                let built = Topology::new(&mesh, element).map_err(|e| e.in_particle(p))?;
                topologies[template] = Some(built.clone());
                built
            }
        };
        bodies.push(
            Body::with_topology(topology, mesh, material, rho, mass)
                .map_err(|e| e.in_particle(p))?,
        );
    }
    Ok(bodies)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> MeshTemplate {
        MeshTemplate {
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            boundary: vec![0, 1, 2, 3],
        }
    }

    fn nodes(x0: f64) -> Vec<[f64; 2]> {
        vec![[x0, 0.0], [x0 + 1.0, 0.0], [x0 + 1.0, 1.0], [x0, 1.0]]
    }

    #[test]
    fn particles_of_one_template_share_its_topology() {
        let mat = NeoHookean::new(1e6, 0.3).unwrap();
        let bodies = bodies_from_templates(
            &[square(), square()],
            vec![(0, nodes(0.0)), (0, nodes(2.0)), (1, nodes(4.0))],
            mat,
            1000.0,
            ElementKind::T3,
            MassKind::Lumped,
        )
        .unwrap();
        assert!(Arc::ptr_eq(bodies[0].topology(), bodies[1].topology()));
        assert!(!Arc::ptr_eq(bodies[0].topology(), bodies[2].topology()));
        assert_eq!(bodies[1].q()[0], 2.0);
    }

    #[test]
    fn bad_inputs_are_named() {
        let mat = NeoHookean::new(1e6, 0.3).unwrap();
        let build = |particles, rho| {
            bodies_from_templates(
                &[square()],
                particles,
                mat,
                rho,
                ElementKind::T3,
                MassKind::Lumped,
            )
            .unwrap_err()
            .to_string()
        };
        let e = build(vec![(1, nodes(0.0))], 1000.0);
        assert!(
            e.contains("particle 0: template index 1 out of range"),
            "{e}"
        );
        let e = build(vec![(0, nodes(0.0))], -1.0);
        assert!(e.contains("material.rho"), "{e}");
        let e = ElementKind::from_name("t6").unwrap_err().to_string();
        assert_eq!(
            e,
            "invalid value for `material.element`: t6 (allowed: \"t3\" or \"averaged_nodal_j\")"
        );
        assert_eq!(
            MassKind::from_name("consistent").unwrap(),
            MassKind::Consistent
        );
        assert!(MassKind::from_name("diagonal").is_err());
    }
}
