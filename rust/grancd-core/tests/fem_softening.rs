//! An iteration matrix M + θ²h²K_T that is not SPD (K_T of a strongly compressed, nearly
//! incompressible body is indefinite) gets a mass shift until it factorises; the θ-step still converges
//! to the equation R(v) = 0, because the iteration matrix only sets the Newton rate.

mod common;

use common::{affine_positions, block_mesh};
use grancd_core::fem::{Body, BodyOptions, BodyStepper, CholeskyFactor, ThetaParams};
use grancd_core::material::NeoHookean;
use grancd_core::GrancdError;

fn compressed_stepper() -> BodyStepper {
    let mesh = block_mesh(0.02, 0.02, 6, 6, 0.2, 7);
    let mat = NeoHookean::new(0.45e6, 0.495).unwrap();
    let mut body = Body::new(mesh.clone(), mat, 1180.0, BodyOptions::default()).unwrap();
    // hydrostatic compression J = 0.98: pressure λ|ln J| ≈ 3e5 Pa > μ, so K_T is indefinite
    let q = affine_positions(&mesh, [[0.99, 0.0], [0.0, 0.99]], [0.0, 0.0]);
    body.set_positions(&q).unwrap();
    BodyStepper::new(body).unwrap()
}

#[test]
fn indefinite_iteration_matrix_is_shifted_and_the_step_converges() {
    let mut stepper = compressed_stepper();
    let n = stepper.body().n_dofs();
    let q = stepper.body().q().to_vec();
    let p = ThetaParams {
        h: 1e-2,
        theta: 1.0,
        v_ref: 1e-3,
        f_ref: 1e-9,
        max_iter: 200,
        ..Default::default()
    };
    // the plain matrix M + h²K_T is not positive definite here
    let mut f = vec![0.0; n];
    let mut k = vec![0.0; stepper.body().symbolic().nnz()];
    stepper
        .body()
        .internal_force_and_tangent(&q, 0.0, &mut f, &mut k)
        .unwrap();
    k.iter_mut().for_each(|x| *x *= p.h * p.h);
    stepper.body().add_mass_to(&mut k, 1.0);
    let mut plain = CholeskyFactor::new(stepper.body().symbolic().clone());
    assert!(matches!(
        plain.refactor(&k),
        Err(GrancdError::FactorisationFailed { .. })
    ));
    // the stepper shifts it and the step converges to R(v) = 0
    let report = stepper.step_without_contact(&p).unwrap();
    assert!(stepper.softened_factorisations() >= 1);
    assert!(
        *report.residuals.last().unwrap() <= p.tol_r,
        "{:?}",
        report.residuals
    );
    // released from the compressed state (J = 0.98) the block expands: its area grows
    let start = stepper.body().deformed_area(&q).unwrap();
    let area = stepper.body().deformed_area(stepper.body().q()).unwrap();
    assert!(area > start * (1.0 + 1e-3), "area {area:e} from {start:e}");
}
