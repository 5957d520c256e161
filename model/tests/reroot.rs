//! Re-rooting at the other foot (a support switch) keeps the body where it is and as it moves.

mod support;

use common::{Side, SplitMix64};
use model::{energy, forward_kinematics, world_velocities, Data, Humanoid};
use support::{max_abs_diff, random_state};

#[test]
fn rerooting_preserves_every_link_pose_velocity_and_the_energy() {
    let h = Humanoid::default_model().expect("model");
    let mut rng = SplitMix64::new(11);
    for from in [Side::Right, Side::Left] {
        let (a, b) = (h.floating(from), h.floating(from.other()));
        let (mut da, mut db) = (Data::new(a), Data::new(b));
        for _ in 0..100 {
            let (q, qd, _) = random_state(&mut rng, a.nq());
            let (mut q2, mut qd2) = (vec![0.0; b.nq()], vec![0.0; b.nq()]);
            h.reroot_state(from, &mut da, &q, &qd, &mut q2, &mut qd2)
                .expect("reroot");
            forward_kinematics(a, &mut da, &q).expect("fk");
            world_velocities(a, &mut da, &qd).expect("vel");
            forward_kinematics(b, &mut db, &q2).expect("fk");
            world_velocities(b, &mut db, &qd2).expect("vel");
            for (ia, link) in a.links.iter().enumerate().skip(2) {
                let ib = b.link_index(&link.name).expect("same links");
                // Link frames move to the new proximal joint: compare the centres of mass.
                let ca = da.world_pos[ia] + da.world_rot[ia] * link.com;
                let cb = db.world_pos[ib] + db.world_rot[ib] * b.links[ib].com;
                assert!(
                    (ca - cb).norm() < 1e-12,
                    "{}: com moved by {:e} m",
                    link.name,
                    (ca - cb).norm()
                );
                assert!(
                    (da.world_rot[ia] - db.world_rot[ib]).amax() < 1e-12,
                    "{}: rotation changed",
                    link.name
                );
                let va = da.vel[ia] + da.omega[ia].cross(&(da.world_rot[ia] * link.com));
                let vb = db.vel[ib] + db.omega[ib].cross(&(db.world_rot[ib] * b.links[ib].com));
                assert!(
                    (va - vb).norm() < 1e-11,
                    "{}: velocity changed by {:e}",
                    link.name,
                    (va - vb).norm()
                );
                assert!(
                    (da.omega[ia] - db.omega[ib]).norm() < 1e-11,
                    "{}: angular velocity changed",
                    link.name
                );
            }
            let ea = energy(a, &mut da, &q, &qd).expect("e");
            let eb = energy(b, &mut db, &q2, &qd2).expect("e");
            assert!(
                (ea.0 - eb.0).abs() < 1e-9 && (ea.1 - eb.1).abs() < 1e-9,
                "energy {ea:?} became {eb:?}"
            );
            // And back again: the original state.
            let (mut q3, mut qd3) = (vec![0.0; a.nq()], vec![0.0; a.nq()]);
            h.reroot_state(from.other(), &mut db, &q2, &qd2, &mut q3, &mut qd3)
                .expect("reroot back");
            assert!(
                max_abs_diff(&q3, &q) < 1e-12 && max_abs_diff(&qd3, &qd) < 1e-12,
                "round trip changed the state"
            );
        }
    }
}

#[test]
fn legs_swap_roles_with_flipped_signs() {
    let h = Humanoid::default_model().expect("model");
    let (r, l) = (h.fixed(Side::Right), h.fixed(Side::Left));
    assert_eq!(r.links[0].name, "r_foot");
    assert_eq!(l.links[0].name, "l_foot");
    assert_eq!(l.links[6].name, "r_foot");
    // Knee limits: the support knee flexes with q3 > 0, the free knee with q6 < 0, whichever foot supports.
    for m in [r, l] {
        assert!(
            m.joints[2].lower >= 0.0,
            "{}: support knee may hyperextend",
            m.links[0].name
        );
        assert!(
            m.joints[5].upper <= 0.0,
            "{}: free knee may hyperextend",
            m.links[0].name
        );
    }
    // Re-rooting the left-rooted tree back at the right foot gives the file's own tree.
    let file = model::urdf::parse(model::DEFAULT_URDF).expect("parse");
    let swap = |name: &str, reversed: bool| match name
        .strip_prefix("joint")
        .and_then(|k| k.parse::<usize>().ok())
    {
        Some(k) if reversed && (2..=7).contains(&k) => format!("joint{}", 9 - k),
        _ => name.to_string(),
    };
    let (back, _) = l
        .reroot(6, l.frame_index("r_sole").expect("r_sole"), "l_sole", swap)
        .expect("reroot");
    // And writing a model as URDF and reading it again loses nothing.
    let written = model::urdf::parse(&model::urdf::write(&file)).expect("parse written");
    for other in [&back, &written] {
        assert_eq!(file.joints.len(), other.joints.len());
        for (a, b) in file.joints.iter().zip(&other.joints) {
            assert_eq!(a.name, b.name);
            assert_eq!(a.parent, b.parent, "{} parent", a.name);
            assert!(
                (a.placement_pos - b.placement_pos).norm() < 1e-12,
                "{} placement",
                a.name
            );
            assert!((a.axis - b.axis).norm() < 1e-12, "{} axis", a.name);
            assert_eq!(
                (a.lower, a.upper, a.effort, a.damping),
                (b.lower, b.upper, b.effort, b.damping),
                "{} limits",
                a.name
            );
        }
        for (a, b) in file.links.iter().zip(&other.links) {
            assert_eq!(a.name, b.name);
            assert!(
                (a.com - b.com).norm() < 1e-12
                    && (a.inertia - b.inertia).amax() < 1e-12
                    && a.mass == b.mass,
                "{} inertia",
                a.name
            );
        }
    }
}
