//! A dynamics step allocates nothing: a counting global allocator around the calls.

use measure::alloc_count::{allocations, Counting};

use common::{Side, SplitMix64};
use model::{
    crba, forward_dynamics, inverse_dynamics_with_friction, point_jacobian, point_position, rnea,
    Data, Humanoid, Rk4,
};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn dynamics_step_does_not_allocate() {
    let h = Humanoid::default_model().expect("model");
    let model = h.floating(Side::Right);
    let n = model.nq();
    let mut data = Data::new(model);
    let mut other = Data::new(h.floating(Side::Left));
    let mut rk = Rk4::new(model);
    let mut rng = SplitMix64::new(9);
    let mut q: Vec<f64> = (0..n).map(|_| rng.range(-0.5, 0.5)).collect();
    let mut qd: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
    let qdd: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
    let tau: Vec<f64> = (0..n).map(|_| rng.range(-10.0, 10.0)).collect();
    let (mut q2, mut qd2) = (vec![0.0; n], vec![0.0; n]);
    let mut jac = vec![0.0; 3 * n];
    let (head_link, head_pos) = h.head_point(Side::Right);

    let before = allocations();
    for _ in 0..10 {
        rnea(model, &mut data, &q, &qd, &qdd).expect("rnea");
        inverse_dynamics_with_friction(model, &mut data, &q, &qd, &qdd).expect("id");
        crba(model, &mut data, &q).expect("crba");
        let p = point_position(&data, head_link + 2, &head_pos);
        point_jacobian(model, &data, head_link + 2, &p, &mut jac);
        forward_dynamics(model, &mut data, &q, &qd, &tau).expect("fd");
        rk.step(model, &mut data, &mut q, &mut qd, &tau, 1e-3)
            .expect("rk4");
        h.reroot_state(Side::Right, &mut data, &q, &qd, &mut q2, &mut qd2)
            .expect("reroot");
        h.reroot_state(Side::Left, &mut other, &q2, &qd2, &mut q, &mut qd)
            .expect("reroot");
    }
    let count = allocations() - before;
    assert_eq!(
        count, 0,
        "{count} heap allocations inside the dynamics calls"
    );
}
