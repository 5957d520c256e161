//! The classic identities of rigid-body dynamics on the humanoid, on random states.

mod support;

use common::{Side, SplitMix64};
use model::{
    crba, energy, forward_dynamics, gravity_torques, inverse_dynamics_with_friction, rnea, Data,
    Humanoid, Rk4,
};
use support::{max_abs_diff, random_state};

fn models() -> Vec<model::Model> {
    let h = Humanoid::default_model().expect("model");
    vec![
        h.fixed(Side::Right).clone(),
        h.fixed(Side::Left).clone(),
        h.floating(Side::Right).clone(),
        h.floating(Side::Left).clone(),
    ]
}

#[test]
fn mass_and_height_come_out_of_the_file() {
    let h = Humanoid::default_model().expect("model");
    let m = h.fixed(Side::Right);
    assert!(
        (m.total_mass() - 64.2).abs() < 1e-9,
        "total mass {}",
        m.total_mass()
    );
    // Height: top of the highest visual box minus the lowest sole, at q = 0.
    let zero = m.zero_pose();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (i, l) in m.links.iter().enumerate() {
        for b in &l.visual {
            let c = zero[i].1 + zero[i].0 * b.pos;
            let half = (zero[i].0 * b.rot).abs() * b.size * 0.5;
            lo = lo.min(c.z - half.z);
            hi = hi.max(c.z + half.z);
        }
    }
    assert!(
        (hi - lo - 1.70).abs() < 1e-9,
        "height {} (from {lo} to {hi})",
        hi - lo
    );
    assert!(lo.abs() < 1e-12, "the sole should be at z = 0, is at {lo}");
}

#[test]
fn mass_matrix_columns_are_inverse_dynamics_of_unit_accelerations() {
    let mut rng = SplitMix64::new(1);
    for model in models() {
        let n = model.nq();
        let mut data = Data::new(&model);
        for _ in 0..20 {
            let (q, qd, _) = random_state(&mut rng, n);
            crba(&model, &mut data, &q).expect("crba");
            let m = data.mass_matrix.clone();
            let zeros = vec![0.0; n];
            rnea(&model, &mut data, &q, &qd, &zeros).expect("rnea");
            let bias = data.tau.clone();
            for i in 0..n {
                let mut e = vec![0.0; n];
                e[i] = 1.0;
                rnea(&model, &mut data, &q, &qd, &e).expect("rnea");
                for r in 0..n {
                    let col = data.tau[r] - bias[r];
                    assert!(
                        (col - m[(r, i)]).abs() < 1e-10,
                        "M[{r}][{i}] = {} but ID gives {col}",
                        m[(r, i)]
                    );
                }
            }
        }
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = SplitMix64::new(2);
    for model in models() {
        let mut data = Data::new(&model);
        for _ in 0..100 {
            let (q, _, _) = random_state(&mut rng, model.nq());
            crba(&model, &mut data, &q).expect("crba");
            let m = &data.mass_matrix;
            assert!((m - m.transpose()).amax() < 1e-12);
            let eig = m.clone().symmetric_eigen().eigenvalues;
            assert!(eig.min() > 1e-6, "smallest eigenvalue {}", eig.min());
        }
    }
}

#[test]
fn forward_dynamics_inverts_inverse_dynamics() {
    let mut rng = SplitMix64::new(3);
    for model in models() {
        let mut data = Data::new(&model);
        for _ in 0..100 {
            let (q, qd, qdd) = random_state(&mut rng, model.nq());
            inverse_dynamics_with_friction(&model, &mut data, &q, &qd, &qdd).expect("id");
            let tau = data.tau.clone();
            forward_dynamics(&model, &mut data, &q, &qd, &tau).expect("fd");
            let err = max_abs_diff(&data.qdd, &qdd);
            assert!(err < 1e-8, "FD(ID(qdd)) differs from qdd by {err}");
        }
    }
}

#[test]
fn gravity_is_the_bias_at_rest_and_matches_the_potential_gradient() {
    let h = Humanoid::default_model().expect("model");
    let model = h.fixed(Side::Right);
    let n = model.nq();
    let mut data = Data::new(model);
    let mut rng = SplitMix64::new(4);
    for _ in 0..20 {
        let (q, _, _) = random_state(&mut rng, n);
        gravity_torques(model, &mut data, &q).expect("g");
        let g = data.tau.clone();
        let zeros = vec![0.0; n];
        for i in 0..n {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[i] += 1e-6;
            qm[i] -= 1e-6;
            let up = energy(model, &mut data, &qp, &zeros).expect("e").1;
            let um = energy(model, &mut data, &qm, &zeros).expect("e").1;
            let grad = (up - um) / 2e-6;
            assert!(
                (grad - g[i]).abs() < 1e-6,
                "dU/dq{} = {grad}, g = {}",
                i + 1,
                g[i]
            );
        }
    }
}

#[test]
fn kinetic_energy_is_half_qd_m_qd() {
    let mut rng = SplitMix64::new(5);
    for model in models() {
        let mut data = Data::new(&model);
        for _ in 0..50 {
            let (q, qd, _) = random_state(&mut rng, model.nq());
            let (kin, _) = energy(&model, &mut data, &q, &qd).expect("energy");
            crba(&model, &mut data, &q).expect("crba");
            let v = nalgebra::DVector::from_column_slice(&qd);
            let quad = 0.5 * (v.transpose() * &data.mass_matrix * &v)[(0, 0)];
            assert!(
                (kin - quad).abs() < 1e-9 * quad.max(1.0),
                "link sum {kin}, ½q̇ᵀMq̇ {quad}"
            );
        }
    }
}

/// No torque, no damping, no contact: the robot falls and flails about joint 1 for 2 s.
#[test]
fn energy_is_conserved_without_torque_damping_or_contact() {
    let h = Humanoid::default_model().expect("model");
    for base in [false, true] {
        let mut model = if base {
            h.floating(Side::Left).clone()
        } else {
            h.fixed(Side::Right).clone()
        };
        for j in &mut model.joints {
            j.damping = 0.0;
        }
        let n = model.nq();
        let mut data = Data::new(&model);
        let mut rng = SplitMix64::new(6);
        let mut q: Vec<f64> = (0..n).map(|_| rng.range(-0.3, 0.3)).collect();
        let mut qd: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
        let tau = vec![0.0; n];
        let (k0, u0) = energy(&model, &mut data, &q, &qd).expect("energy");
        let e0 = k0 + u0;
        let mut rk = Rk4::new(&model);
        let dt = 1e-4;
        let (mut worst, mut kmax) = (0.0f64, 0.0f64);
        for _ in 0..20_000 {
            rk.step(&model, &mut data, &mut q, &mut qd, &tau, dt)
                .expect("step");
            let (k, u) = energy(&model, &mut data, &q, &qd).expect("energy");
            worst = worst.max((k + u - e0).abs());
            kmax = kmax.max(k);
        }
        // Relative to the energy that moved: the kinetic energy reached (the potential's zero is arbitrary).
        let rel = worst / kmax;
        println!("floating base {base}: max |ΔE| = {worst:.3e} J over 2 s, peak kinetic {kmax:.1} J, relative {rel:.2e}");
        assert!(
            kmax > 50.0,
            "the robot should have fallen (peak kinetic energy {kmax} J)"
        );
        assert!(rel <= 1e-6, "relative energy drift {rel:.3e} > 1e-6");
    }
}
