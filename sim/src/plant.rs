//! The simulated robot on the floor: the floating-base humanoid rooted at the supporting
//! foot, ground contact with Coulomb friction, joint limits, support switching by the paper's
//! rule, and fall detection. One [`Plant::step`] advances one control period.
//!
//! Each step (time-stepping, semi-implicit Euler with implicit joint damping):
//! 1. M(q), h + g by the Newton–Euler passes, H = M + dt·D;
//! 2. the free velocity v* = H⁻¹ (M v + dt (τ − h − g));
//! 3. contact and limit impulses λ by projected Gauss–Seidel ([`crate::contact`]):
//!    unilateral normal impulses, friction inside the cone, a small penetration correction;
//! 4. v⁺ = v* + H⁻¹ Jᵀ λ, q⁺ = q + dt v⁺;
//! 5. contact phases, the support switch, falls.
//!
//! The paper's joint 1 is the supporting foot's pitch; its "prismatic joint while slipping" is
//! the base x coordinate of the floating base (joint 1's origin slides along the floor).

use common::msg::{state_flags, PlantState, NO_SEQ};
use common::{ContactPhase, Side, N_JOINTS};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::config::PlantConfig;
use crate::contact::{Constraints, RowKind};
use crate::error::{Fall, SimError};
use common::config::BadValue;
use model::crba::crba_from_poses;
use model::fd::{ltdl, ltdl_solve};
use model::humanoid::NQ_BASE;
use model::kinematics::{point_jacobian, relative_poses, world_poses, world_velocities};
use model::links;
use model::rnea::bias_passes;
use model::{Data, Humanoid};

/// Contact of one physical foot with the floor after a step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct FootContact {
    /// Phase.
    pub phase: ContactPhase,
    /// Normal force at the heel and toe points, N (impulse / dt).
    pub normal: [f64; 2],
    /// Friction force along x at the heel and toe, N.
    pub friction: [f64; 2],
    /// Largest sliding speed of a touching sole point, m/s.
    pub slide_speed: f64,
    /// Lowest sole point height, m (negative: penetration).
    pub lowest: f64,
}

/// The plant's state.
#[derive(Debug, Clone, PartialEq)]
pub struct SimState {
    /// Simulation time, s.
    pub t: f64,
    /// Which foot is link 1.
    pub support: Side,
    /// Floating-base coordinates: base x, base z (m) of joint 1's origin, then q1..q17 (rad).
    pub q: [f64; NQ_BASE],
    /// Their rates.
    pub qd: [f64; NQ_BASE],
    /// Time of the last support switch t2, s.
    pub t_switch: f64,
    /// Support switches so far.
    pub switches: u32,
    /// Whether the free foot has left the floor since the last switch.
    pub free_foot_lifted: bool,
    /// Contact by physical foot: index 0 right, 1 left.
    pub contact: [FootContact; 2],
    /// Set when the robot has fallen.
    pub fall: Option<Fall>,
}

impl SimState {
    /// q1..q17, rad.
    pub fn joints(&self) -> [f64; N_JOINTS] {
        let mut out = [0.0; N_JOINTS];
        out.copy_from_slice(&self.q[2..]);
        out
    }

    /// q̇1..q̇17, rad/s.
    pub fn joint_rates(&self) -> [f64; N_JOINTS] {
        let mut out = [0.0; N_JOINTS];
        out.copy_from_slice(&self.qd[2..]);
        out
    }

    /// Contact of the supporting foot.
    pub fn support_contact(&self) -> &FootContact {
        &self.contact[self.support.index()]
    }

    /// Contact of the free foot.
    pub fn free_contact(&self) -> &FootContact {
        &self.contact[self.support.other().index()]
    }
}

/// What happened in one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepInfo {
    /// A support switch happened in this step.
    pub switched: bool,
    /// The step length of that switch: new support pivot x − old, m.
    pub step_length: f64,
    /// Torques that exceeded their joint's limit and were clamped.
    pub clamped: u32,
}

impl StepInfo {
    /// Whether this step walked a step: a support switch whose new support foot landed ahead
    /// of the old one (step length > 0). What every "steps" count counts.
    pub fn forward_step(&self) -> bool {
        self.switched && self.step_length > 0.0
    }
}

/// A link's visual box: (link index, centre, rotation, size) in the link frame.
type VisualBox = (usize, Vector3<f64>, Matrix3<f64>, Vector3<f64>);

/// Links of the floating model: support foot and free foot.
const SUPPORT_FOOT: usize = links::SUPPORT_FOOT + links::BASE_LINKS;
const FREE_FOOT: usize = links::FREE_FOOT + links::BASE_LINKS;

/// The simulated robot.
#[derive(Debug, Clone)]
pub struct Plant {
    humanoid: Humanoid,
    cfg: PlantConfig,
    data: [Data; 2],
    cons: Constraints,
    /// Current state.
    pub state: SimState,
    /// Sole points (heel, toe) of each foot link in its frame, for the model rooted at each side:
    /// [side][0 support foot, 1 free foot][heel, toe].
    soles: [[[Vector3<f64>; 2]; 2]; 2],
    /// Links that must not touch the floor, per rooted model, with their visual boxes.
    no_touch: [Vec<VisualBox>; 2],
    warm: [[f64; 4]; 2],
    rhs: Vec<f64>,
    tau: Vec<f64>,
    jac: Vec<f64>,
    q_swap: Vec<f64>,
    qd_swap: Vec<f64>,
}

impl Plant {
    /// A plant at its initial state. Validates `cfg` first.
    pub fn new(humanoid: Humanoid, cfg: PlantConfig) -> Result<Self, SimError> {
        cfg.validate()?;
        let mut humanoid = humanoid;
        if cfg.trunk_mass_scale != 1.0 {
            humanoid = humanoid.with_link_mass_scaled("upper_body", cfg.trunk_mass_scale)?;
        }
        let n = NQ_BASE;
        let sides = [Side::Right, Side::Left];
        let data = sides.map(|s| Data::new(humanoid.floating(s)));
        let soles = sides.map(|s| humanoid.sole_edges(s));
        let no_touch = sides.map(|s| {
            let m = humanoid.floating(s);
            let mut v = Vec::new();
            for (i, l) in m.links.iter().enumerate() {
                if i == SUPPORT_FOOT || i == FREE_FOOT {
                    continue;
                }
                for b in &l.visual {
                    v.push((i, b.pos, b.rot, b.size));
                }
            }
            v
        });
        for p in &cfg.pushes {
            if humanoid.fixed(Side::Right).link_index(&p.link).is_none() {
                return Err(BadValue {
                    key: "plant.pushes.link".into(),
                    value: p.link.clone(),
                    expected: "the name of a link of the model".into(),
                }
                .into());
            }
        }
        let mut q = [0.0; NQ_BASE];
        q[2..].copy_from_slice(&cfg.initial_q);
        let mut qd = [0.0; NQ_BASE];
        qd[0] = cfg.initial_speed;
        let mut plant = Self {
            state: SimState {
                t: 0.0,
                support: cfg.initial_support,
                q,
                qd,
                t_switch: 0.0,
                switches: 0,
                free_foot_lifted: false,
                contact: [FootContact::default(); 2],
                fall: None,
            },
            humanoid,
            data,
            cons: Constraints::new(n),
            soles,
            no_touch,
            warm: [[0.0; 4]; 2],
            rhs: vec![0.0; n],
            tau: vec![0.0; n],
            jac: vec![0.0; 3 * n],
            q_swap: vec![0.0; n],
            qd_swap: vec![0.0; n],
            cfg,
        };
        plant.place_on_floor()?;
        Ok(plant)
    }

    /// What the robot's sensors read in the current state, as message number `seq` of run
    /// `run_id`: encoders, the support foot's IMU pitch, foot switches (the stamps, the flags
    /// but `FALLEN`, and `torque_seq_applied` are the caller's).
    pub fn state_message(&self, run_id: u64, seq: u64) -> PlantState {
        let s = &self.state;
        let mut m = PlantState {
            run_id,
            seq,
            t_sim: s.t,
            dt: self.cfg.dt,
            q: s.joints(),
            qd: s.joint_rates(),
            t_switch: s.t_switch,
            torque_seq_applied: NO_SEQ,
            steps: s.switches,
            support: s.support.index() as u8,
            contact_phase: [s.contact[0].phase as u8, s.contact[1].phase as u8],
            ..PlantState::default()
        };
        if s.fall.is_some() {
            m.flags |= state_flags::FALLEN;
        }
        m
    }

    /// The model (for kinematics of observers).
    pub fn humanoid(&self) -> &Humanoid {
        &self.humanoid
    }

    /// The configuration in force.
    pub fn config(&self) -> &PlantConfig {
        &self.cfg
    }

    /// Lift or lower the base so the lowest sole point of the support foot is on the floor.
    fn place_on_floor(&mut self) -> Result<(), SimError> {
        self.kinematics()?;
        let s = self.state.support.index();
        let d = &self.data[s];
        let low = self.soles[s][0]
            .iter()
            .map(|p| (d.world_pos[SUPPORT_FOOT] + d.world_rot[SUPPORT_FOOT] * p).z)
            .fold(f64::INFINITY, f64::min);
        self.state.q[1] -= low;
        self.kinematics()?;
        Ok(())
    }

    fn kinematics(&mut self) -> Result<(), SimError> {
        let s = self.state.support.index();
        let m = self.humanoid.floating(self.state.support);
        model::forward_kinematics(m, &mut self.data[s], &self.state.q)?;
        world_velocities(m, &mut self.data[s], &self.state.qd)?;
        Ok(())
    }

    /// World position (m) and rotation of the head reference frame at the current state.
    pub fn head_pose(&self) -> (Vector3<f64>, Matrix3<f64>) {
        let s = self.state.support.index();
        let (link, p) = self.humanoid.head_point(self.state.support);
        let d = &self.data[s];
        (
            d.world_pos[link + links::BASE_LINKS] + d.world_rot[link + links::BASE_LINKS] * p,
            d.world_rot[link + links::BASE_LINKS],
        )
    }

    /// Scratch data of the current rooting, with kinematics and world velocities of the
    /// current state filled in.
    pub fn data(&self) -> &Data {
        &self.data[self.state.support.index()]
    }

    /// The torque a step applies for `tau`: τ1 = 0 (joint 1 is unactuated), every other joint
    /// clamped to its effort limit; and how many were clamped.
    pub fn clamp_torque(&self, tau: &[f64; N_JOINTS]) -> ([f64; N_JOINTS], u32) {
        let model = self.humanoid.floating(self.state.support);
        let mut out = [0.0; N_JOINTS];
        let mut clamped = 0;
        for k in 1..N_JOINTS {
            let lim = model.joints[k + 2].effort;
            out[k] = if tau[k].abs() > lim {
                clamped += 1;
                tau[k].clamp(-lim, lim)
            } else {
                tau[k]
            };
        }
        (out, clamped)
    }

    /// Advance one step of `dt` under joint torques `tau` (N·m, q1..q17; τ1 is ignored: joint 1
    /// is unactuated). Torques beyond a joint's effort limit are clamped and counted.
    pub fn step(&mut self, tau: &[f64; N_JOINTS]) -> Result<StepInfo, SimError> {
        if let Some((i, &v)) = tau.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(SimError::NonFiniteTorque {
                joint: i + 1,
                value: v,
            });
        }
        let cfg = &self.cfg;
        let dt = cfg.dt;
        let support = self.state.support;
        let s = support.index();
        let model = self.humanoid.floating(support);
        let n = NQ_BASE;
        let mut info = StepInfo::default();
        let (applied, clamped) = self.clamp_torque(tau);
        info.clamped = clamped;
        self.tau.iter_mut().for_each(|x| *x = 0.0);
        self.tau[2..].copy_from_slice(&applied);
        let data = &mut self.data[s];
        let (q, qd) = (&mut self.state.q, &mut self.state.qd);
        relative_poses(model, data, q);
        world_poses(model, data);
        crba_from_poses(model, data);
        // Pushes: τ += Jᵀ F at the link's centre of mass.
        for p in &cfg.pushes {
            if self.state.t >= p.start && self.state.t < p.start + p.duration {
                let link = model.link_index(&p.link).unwrap_or(0);
                let c = data.world_pos[link] + data.world_rot[link] * model.links[link].com;
                point_jacobian(model, data, link, &c, &mut self.jac);
                let f = Vector3::from(p.force);
                for i in 0..n {
                    self.tau[i] += self.jac[3 * i] * f.x
                        + self.jac[3 * i + 1] * f.y
                        + self.jac[3 * i + 2] * f.z;
                }
            }
        }
        bias_passes(model, data, qd);
        // rhs = M v + dt (τ − h − g); H = M + dt D.
        for i in 0..n {
            let mv: f64 = qd
                .iter()
                .enumerate()
                .map(|(j, v)| data.mass_matrix[(i, j)] * v)
                .sum();
            self.rhs[i] = mv + dt * (self.tau[i] - data.tau[i]);
        }
        data.factor.copy_from(&data.mass_matrix);
        for i in 0..n {
            data.factor[(i, i)] += dt * model.joints[i].damping;
        }
        ltdl(model, &mut data.factor)?;
        ltdl_solve(model, &data.factor, &mut self.rhs);

        // Constraint rows at the current configuration.
        let cons = &mut self.cons;
        cons.clear();
        let mut foot_rows = [[None::<usize>; 2]; 2]; // [physical side][heel, toe] -> normal row
        for (slot, link) in [SUPPORT_FOOT, FREE_FOOT].into_iter().enumerate() {
            let phys = if slot == 0 { support } else { support.other() };
            let ps = phys.index();
            for (pt, local) in self.soles[s][slot].iter().enumerate() {
                let p = data.world_pos[link] + data.world_rot[link] * local;
                if p.z > cfg.contact_margin {
                    self.warm[ps][2 * pt] = 0.0;
                    self.warm[ps][2 * pt + 1] = 0.0;
                    continue;
                }
                let target = if p.z > 0.0 {
                    -p.z / dt
                } else {
                    -cfg.stabilization * p.z / dt
                };
                point_jacobian(model, data, link, &p, &mut self.jac);
                let Some(rn) = cons.push(RowKind::Normal, target, self.warm[ps][2 * pt]) else {
                    continue;
                };
                for (r, col) in cons
                    .row_jacobian(rn)
                    .iter_mut()
                    .zip(self.jac.chunks_exact(3))
                {
                    *r = col[2];
                }
                let Some(rt) = cons.push(
                    RowKind::Friction { normal: rn },
                    0.0,
                    self.warm[ps][2 * pt + 1],
                ) else {
                    continue;
                };
                for (r, col) in cons
                    .row_jacobian(rt)
                    .iter_mut()
                    .zip(self.jac.chunks_exact(3))
                {
                    *r = col[0];
                }
                foot_rows[ps][pt] = Some(rn);
            }
        }
        for (i, (j, qi)) in model.joints.iter().zip(q.iter()).enumerate().skip(2) {
            let margin = 0.05;
            for (gap, sign) in [(qi - j.lower, 1.0), (j.upper - qi, -1.0)] {
                if gap.is_finite() && gap < margin {
                    let target = if gap > 0.0 {
                        -gap / dt
                    } else {
                        -cfg.stabilization * gap / dt
                    };
                    if let Some(r) = cons.push(RowKind::Limit, target, 0.0) {
                        cons.row_jacobian(r)[i] = sign;
                    }
                }
            }
        }
        cons.solve(
            model,
            &data.factor,
            &mut self.rhs,
            cfg.friction,
            cfg.solver_iterations,
        );
        qd.copy_from_slice(&self.rhs);
        for i in 0..n {
            q[i] += dt * qd[i];
        }
        self.state.t += dt;

        // Contact phases from the impulses and the sliding velocities.
        for (ps, rows) in foot_rows.iter().enumerate() {
            let mut c = FootContact::default();
            let mut touching = [false; 2];
            for (pt, row) in rows.iter().enumerate() {
                if let Some(rn) = *row {
                    let (ln, lt) = (cons.impulse[rn], cons.impulse[rn + 1]);
                    self.warm[ps][2 * pt] = ln;
                    self.warm[ps][2 * pt + 1] = lt;
                    c.normal[pt] = ln / dt;
                    c.friction[pt] = lt / dt;
                    if ln > 1e-9 {
                        touching[pt] = true;
                        c.slide_speed = c.slide_speed.max(cons.velocity[rn + 1].abs());
                    }
                }
            }
            c.phase = match touching {
                [false, false] => ContactPhase::Swing,
                _ if c.slide_speed > cfg.slip_speed => ContactPhase::Slipping,
                [true, true] => ContactPhase::Flat,
                [false, true] => ContactPhase::Toe,
                [true, false] => ContactPhase::Heel,
            };
            self.state.contact[ps] = c;
        }
        if let Some((i, v)) = q
            .iter()
            .chain(qd.iter())
            .enumerate()
            .find(|(_, v)| !v.is_finite() || v.abs() > 1e4)
        {
            return Err(SimError::Diverged {
                t: self.state.t,
                what: format!("coordinate {i} = {v}"),
            });
        }
        self.kinematics()?;
        let s = support.index();
        {
            let d = &self.data[s];
            for (ps, slot) in [(support.index(), 0usize), (support.other().index(), 1)] {
                let link = if slot == 0 { SUPPORT_FOOT } else { FREE_FOOT };
                self.state.contact[ps].lowest = self.soles[s][slot]
                    .iter()
                    .map(|p| (d.world_pos[link] + d.world_rot[link] * p).z)
                    .fold(f64::INFINITY, f64::min);
            }
        }

        // The paper's support switch: the contacting foot becomes the supporting foot when it
        // stops slipping; the old one is then the free foot (it stays in double support until
        // it leaves the floor, which re-arms the next switch).
        let free = *self.state.free_contact();
        if !free.phase.touching() && free.lowest > self.cfg.lift_height {
            self.state.free_foot_lifted = true;
        }
        let load = free.normal[0] + free.normal[1];
        if self.state.free_foot_lifted
            && free.phase.touching()
            && free.phase != ContactPhase::Slipping
            && load >= self.cfg.switch_min_force
        {
            let old_x = self.state.q[0];
            self.switch_support()?;
            info.switched = true;
            info.step_length = self.state.q[0] - old_x;
        }
        self.check_fall();
        Ok(info)
    }

    /// Make the free foot the supporting foot now: re-root the tree at it, carrying the state
    /// over so that every link keeps its world pose and velocity; t2 becomes the current time.
    pub fn switch_support(&mut self) -> Result<(), SimError> {
        let support = self.state.support;
        let s = support.index();
        let (qs, qds) = (&mut self.q_swap, &mut self.qd_swap);
        self.humanoid.reroot_state(
            support,
            &mut self.data[s],
            &self.state.q,
            &self.state.qd,
            qs,
            qds,
        )?;
        self.state.q.copy_from_slice(qs);
        self.state.qd.copy_from_slice(qds);
        self.state.support = support.other();
        self.state.t_switch = self.state.t;
        self.state.switches += 1;
        self.state.free_foot_lifted = false;
        self.kinematics()?;
        Ok(())
    }

    /// Every link's centre of mass (m) and its velocity (m/s) in the world, by link name, at the
    /// current state (for checks and observers; allocates).
    pub fn link_states(&self) -> Vec<(String, Vector3<f64>, Vector3<f64>)> {
        let d = self.data();
        let m = self.humanoid.floating(self.state.support);
        m.links
            .iter()
            .enumerate()
            .skip(2)
            .map(|(i, l)| {
                let c = d.world_rot[i] * l.com;
                (
                    l.name.clone(),
                    d.world_pos[i] + c,
                    d.vel[i] + d.omega[i].cross(&c),
                )
            })
            .collect()
    }

    /// Total mechanical energy (J) at the current state: kinetic + potential (zero at the floor).
    pub fn energy(&mut self) -> Result<f64, SimError> {
        let support = self.state.support;
        let s = support.index();
        let (k, u) = model::energy(
            self.humanoid.floating(support),
            &mut self.data[s],
            &self.state.q,
            &self.state.qd,
        )?;
        Ok(k + u)
    }

    fn check_fall(&mut self) {
        let (head, _) = self.head_pose();
        if head.z < self.cfg.fall_head_height {
            self.state.fall = Some(Fall::HeadLow { height: head.z });
            return;
        }
        let s = self.state.support.index();
        let d = &self.data[s];
        let model = self.humanoid.floating(self.state.support);
        for (link, pos, rot, size) in &self.no_touch[s] {
            let (r, c) = (
                d.world_rot[*link] * rot,
                d.world_pos[*link] + d.world_rot[*link] * pos,
            );
            let reach = (r.row(2).abs() * size * 0.5)[(0, 0)];
            if c.z - reach < 0.0 {
                self.state.fall = Some(Fall::LinkOnFloor {
                    link: model.links[*link].name.clone(),
                });
                return;
            }
        }
    }
}
