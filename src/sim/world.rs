//! The mechanism in rapier (rapier3d-f64): one reduced-coordinate multibody with every
//! primary link and every gear as a link, revolute joints with the URDF's damping (zero by
//! default, not rapier's 0.1), the base fixed. Forces between bodies (meshes, motors) are
//! applied as world torques on the bodies each step.
//!
//! Generalized coordinates: the primary joints' angles (rad), then every free gear's angle
//! relative to its bearing link about its own axis (the gear frame's z).

use crate::train::GearTrain;
use crate::train::mechanism::Mechanism;
use nalgebra::{DVector, Isometry3, Vector3};
use rapier3d_f64::prelude::*;

/// A rapier world holding a mechanism.
pub struct World {
    /// The rapier world.
    pub physics: PhysicsWorld,
    /// Primary links (0 = base, fixed).
    pub links: Vec<RigidBodyHandle>,
    /// Gear bodies, in the gear train's order.
    pub gears: Vec<RigidBodyHandle>,
    /// Multibody links of the generalized coordinates: links 1..=n (their joints), then
    /// every free gear. Gears borne by the fixed base hang from fixed anchors of their own:
    /// separate one-DoF multibodies, which keeps rapier's dense multibody mass matrix of the
    /// arm small.
    coords: Vec<MultibodyLinkId>,
    /// Per multibody: its index and, per rapier DoF in order, the generalized coordinate
    /// it is (every DoF of these multibodies is one of ours).
    blocks: Vec<(MultibodyIndex, Vec<usize>)>,
    /// Per primary joint: its child link, its parent link and its axis in the child's frame.
    joint_axes: Vec<(RigidBodyHandle, RigidBodyHandle, Vector3<f64>)>,
    /// What [`World::correct_rates`] needs.
    rates: RateCorrection,
}

/// The rigid-mesh model's Coriolis and centrifugal torques for [`World::correct_rates`].
struct RateCorrection {
    arm: crate::arm::PrimaryArm,
    train: GearTrain,
    /// `dM_tot/dq_k` (kg m^2/rad) and the joint angles (rad) they were taken at.
    derivatives: Vec<nalgebra::DMatrix<f64>>,
    at: DVector<f64>,
    /// Whether the correction is applied.
    enabled: bool,
}

impl RateCorrection {
    /// The derivatives are taken again once a joint has turned this far (rad) from where
    /// they were taken: they change by about that fraction of themselves, so the correction
    /// (itself of order dt) is off by about a hundredth of itself. A choice: retaking them
    /// less often costs less (n + 1 evaluations of M_tot each time).
    const RETAKE: f64 = 1e-2;

    /// The torques' change `c(q, v + w) - c(q, v)` (N m) at joint angles q (rad), joint
    /// rates v and their change w (rad/s).
    fn change(&mut self, q: &DVector<f64>, v: &DVector<f64>, w: &DVector<f64>) -> DVector<f64> {
        if self.derivatives.is_empty() || (q - &self.at).amax() > Self::RETAKE {
            let qs = q.as_slice();
            let m =
                crate::train::total_inertia(&self.arm, qs, &self.train).expect("a laid-out train");
            self.derivatives = crate::train::inertia_derivatives(&self.arm, qs, &self.train, &m)
                .expect("a laid-out train");
            self.at = q.clone();
        }
        crate::train::velocity_torques_from(&self.derivatives, &(v + w))
            - crate::train::velocity_torques_from(&self.derivatives, v)
    }
}

fn vec3(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn pose(x: &Isometry3<f64>) -> rapier3d_f64::math::Pose {
    let q = x.rotation.quaternion();
    rapier3d_f64::math::Pose::from_parts(
        vec3(&x.translation.vector),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

/// A revolute joint about `axis` of the frame `frame1` in body 1, `frame2` in body 2.
fn revolute(frame1: &Isometry3<f64>, frame2: &Isometry3<f64>, axis: &Vector3<f64>) -> GenericJoint {
    let to_axis =
        nalgebra::UnitQuaternion::rotation_between(&Vector3::x(), axis).unwrap_or_else(|| {
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
        });
    let f1 = frame1 * nalgebra::Isometry3::from_parts(nalgebra::Translation3::identity(), to_axis);
    let f2 = frame2 * nalgebra::Isometry3::from_parts(nalgebra::Translation3::identity(), to_axis);
    GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
        .local_frame1(pose(&f1))
        .local_frame2(pose(&f2))
        .build()
}

fn fixed_joint(frame1: &Isometry3<f64>) -> GenericJoint {
    GenericJointBuilder::new(JointAxesMask::LOCKED_FIXED_AXES)
        .local_frame1(pose(frame1))
        .local_frame2(pose(&Isometry3::identity()))
        .build()
}

/// Rapier's mass properties of a body: mass (kg), centre of mass and inertia about it
/// (kg m^2), both in the body frame. The principal axes are found here (nalgebra's
/// symmetric eigen-decomposition, a right-handed frame) and handed over as such: parry's
/// own `with_inertia_matrix` returned a wrong principal frame for a gear whose two equal
/// moments exceed the third (its spin moment came out as the others, 5.8 % off).
fn mass_properties(m: f64, com: &Vector3<f64>, inertia: &nalgebra::Matrix3<f64>) -> MassProperties {
    let eigen = nalgebra::SymmetricEigen::new(*inertia);
    let mut axes = eigen.eigenvectors;
    let mut moments = eigen.eigenvalues;
    if axes.determinant() < 0.0 {
        axes.swap_columns(1, 2);
        moments.swap_rows(1, 2);
    }
    let frame = nalgebra::UnitQuaternion::from_matrix(&axes);
    let q = frame.quaternion();
    MassProperties::with_principal_inertia_frame(
        vec3(com),
        m,
        Vector::new(
            moments[0].max(0.0),
            moments[1].max(0.0),
            moments[2].max(0.0),
        ),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

impl World {
    /// Build the world at posture q (rad), gears at their laid-out angles; gravity
    /// (m/s^2, world) as given; time step dt (s) with `substeps` solver substeps.
    pub fn new(
        mech: &Mechanism,
        q: &[f64],
        gravity: Vector3<f64>,
        dt: f64,
        substeps: usize,
    ) -> World {
        let mut physics = PhysicsWorld::new();
        physics.gravity = vec3(&gravity);
        physics.integration_parameters.dt = dt;
        physics.integration_parameters.num_solver_iterations = substeps;
        let posed = mech.arm.pose(q);
        let mut links = Vec::new();
        for (i, link) in mech.arm.links.iter().enumerate() {
            let builder = if i == 0 {
                RigidBodyBuilder::fixed()
            } else {
                RigidBodyBuilder::dynamic()
            };
            let mp = mass_properties(
                link.inertial.mass,
                &link.inertial.com,
                &link.inertial.inertia,
            );
            links.push(
                physics.insert_body(
                    builder
                        .pose(pose(&posed.link_poses[i]))
                        .additional_mass_properties(mp),
                ),
            );
        }
        for (j, joint) in mech.arm.joints.iter().enumerate() {
            let data = revolute(
                &joint.origin.isometry(),
                &Isometry3::identity(),
                &joint.unit_axis().into_inner(),
            );
            physics
                .multibody_joints
                .insert(links[j], links[j + 1], data, true)
                .expect("a tree of links");
        }
        let mut gears = Vec::new();
        for g in &mech.train.gears {
            let inertia = g.rigid_inertia();
            let world = posed.link_poses[g.bearing] * g.origin.isometry();
            let body = physics.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(pose(&world))
                    .additional_mass_properties(mass_properties(
                        inertia.mass,
                        &inertia.com,
                        &inertia.inertia,
                    )),
            );
            let data = if g.fixed {
                fixed_joint(&g.origin.isometry())
            } else {
                revolute(&g.origin.isometry(), &Isometry3::identity(), &Vector3::z())
            };
            let parent = if g.bearing == 0 {
                physics.insert_body(RigidBodyBuilder::fixed().pose(pose(&posed.link_poses[0])))
            } else {
                links[g.bearing]
            };
            physics
                .multibody_joints
                .insert(parent, body, data, true)
                .expect("a tree of links");
            gears.push(body);
        }
        let id = |h: RigidBodyHandle, mj: &MultibodyJointSet| {
            *mj.rigid_body_link(h).expect("in the multibody")
        };
        let link_ids: Vec<MultibodyLinkId> = links
            .iter()
            .map(|&h| id(h, &physics.multibody_joints))
            .collect();
        let free_gears = mech
            .train
            .gears
            .iter()
            .zip(&gears)
            .filter(|(g, _)| !g.fixed)
            .map(|(_, &h)| id(h, &physics.multibody_joints));
        let coords = link_ids[1..].iter().copied().chain(free_gears).collect();
        let joint_axes = mech
            .arm
            .joints
            .iter()
            .enumerate()
            .map(|(j, joint)| (links[j + 1], links[j], joint.unit_axis().into_inner()))
            .collect();
        let mut world = World {
            physics,
            links,
            gears,
            coords,
            blocks: Vec::new(),
            joint_axes,
            rates: RateCorrection {
                arm: mech.arm.clone(),
                train: mech.train.clone(),
                derivatives: Vec::new(),
                at: DVector::zeros(0),
                enabled: true,
            },
        };
        // Start at posture q: rapier's joint coordinates start at zero (the URDF's zero).
        let mut dp = DVector::zeros(world.coords.len());
        dp.rows_mut(0, q.len()).copy_from_slice(q);
        world.displace(&dp);
        world.set_damping(mech);
        world.blocks = world.coordinate_blocks();
        world.factor_mass();
        world
    }

    /// Group the generalized coordinates by multibody, in each multibody's DoF order (the
    /// roots are fixed by now: rapier counts a fixed root's 6 DoFs only until its first
    /// forward kinematics).
    fn coordinate_blocks(&self) -> Vec<(MultibodyIndex, Vec<usize>)> {
        let mut blocks: Vec<(MultibodyIndex, Vec<usize>)> = Vec::new();
        for (k, l) in self.coords.iter().copied().enumerate() {
            let size = self.multibody(l).ndofs();
            let i = match blocks.iter().position(|(m, _)| *m == l.multibody) {
                Some(i) => i,
                None => {
                    blocks.push((l.multibody, vec![usize::MAX; size]));
                    blocks.len() - 1
                }
            };
            blocks[i].1[self.dof_of(l)] = k;
        }
        assert!(
            blocks
                .iter()
                .all(|(_, c)| c.iter().all(|&k| k != usize::MAX)),
            "every DoF of the mechanism's multibodies is a generalized coordinate"
        );
        blocks
    }

    /// Factor every multibody's mass matrix at the present configuration (rapier does so at
    /// each step; this makes [`Self::solve_mass`] usable before the first one).
    pub fn factor_mass(&mut self) {
        for (index, _) in &self.blocks {
            self.physics
                .multibody_joints
                .get_multibody_mut(*index)
                .expect("multibody")
                .dof_inverse_inertia(&self.physics.bodies);
        }
    }

    /// Each multibody with its generalized coordinates in its DoF order.
    fn block_multibodies(&self) -> impl Iterator<Item = (&Multibody, &[usize])> {
        self.blocks.iter().map(|(index, coords)| {
            let mb = self
                .physics
                .multibody_joints
                .get_multibody(*index)
                .expect("multibody");
            (mb, coords.as_slice())
        })
    }

    /// Solve `M x = b` in place for every column of `b` (rows: generalized coordinates), M
    /// the block-diagonal mass matrix rapier factored for its last step (kg m^2, with its
    /// implicit joint damping `dt D`).
    pub fn solve_mass(&self, b: &mut nalgebra::DMatrix<f64>) {
        for (mb, coords) in self.block_multibodies() {
            let mut x =
                nalgebra::DMatrix::from_fn(coords.len(), b.ncols(), |r, c| b[(coords[r], c)]);
            mb.inv_augmented_mass().solve_mut(&mut x);
            for (r, &k) in coords.iter().enumerate() {
                b.row_mut(k).copy_from(&x.row(r));
            }
        }
    }

    /// Generalized accelerations of the last step (rad/s^2): `v_next = v + dt a`.
    pub fn accelerations(&self) -> DVector<f64> {
        let mut a = DVector::zeros(self.coords.len());
        for (mb, coords) in self.block_multibodies() {
            let acc = mb.generalized_acceleration();
            for (r, &k) in coords.iter().enumerate() {
                a[k] = acc[r];
            }
        }
        a
    }

    /// Generalized forces (N m per coordinate) of the forces and torques added for the next
    /// step, and of gravity if `with_gravity`: `sum_b J_b^T w_b` over the bodies.
    pub fn applied_forces(&self, with_gravity: bool) -> DVector<f64> {
        let mut f = DVector::zeros(self.coords.len());
        let g = self.physics.gravity;
        for (mb, coords) in self.block_multibodies() {
            for link in mb.links() {
                let rb = &self.physics.bodies[link.rigid_body_handle()];
                let force = rb.user_force()
                    + if with_gravity {
                        g * rb.mass()
                    } else {
                        Vector::ZERO
                    };
                let torque = rb.user_torque();
                let w = [force.x, force.y, force.z, torque.x, torque.y, torque.z];
                let jac = mb.body_jacobian(link.link_id());
                for (r, &k) in coords.iter().enumerate() {
                    f[k] += (0..6).map(|i| jac[(i, r)] * w[i]).sum::<f64>();
                }
            }
        }
        f
    }

    fn multibody(&self, link: MultibodyLinkId) -> &Multibody {
        self.physics
            .multibody_joints
            .get_multibody(link.multibody)
            .expect("multibody")
    }

    fn multibody_mut(&mut self, link: MultibodyLinkId) -> &mut Multibody {
        self.physics
            .multibody_joints
            .get_multibody_mut(link.multibody)
            .expect("multibody")
    }

    /// Index of a link's coordinate in its multibody's generalized vectors.
    fn dof_of(&self, link: MultibodyLinkId) -> usize {
        self.multibody(link)
            .link(link.id)
            .expect("link")
            .assembly_id()
    }

    /// Generalized velocities (rad/s): primary joints, then free gears.
    pub fn velocities(&self) -> DVector<f64> {
        DVector::from_vec(
            self.coords
                .iter()
                .copied()
                .map(|l| {
                    let mb = self.multibody(l);
                    mb.joint_velocity(mb.link(l.id).expect("link"))[0]
                })
                .collect(),
        )
    }

    /// Add a torque (N m, world) to a body for the next step.
    pub fn add_torque(&mut self, body: RigidBodyHandle, torque: &Vector3<f64>) {
        self.physics.bodies[body].add_torque(vec3(torque), true);
    }

    /// Clear the torques added for the last step.
    pub fn reset_torques(&mut self) {
        for &h in self.links.iter().chain(&self.gears) {
            self.physics.bodies[h].reset_torques(true);
        }
    }

    /// World axis of a body's frame z (gears) or any body-fixed direction.
    pub fn body_axis(&self, body: RigidBodyHandle, local: &Vector3<f64>) -> Vector3<f64> {
        let r = self.physics.bodies[body].rotation();
        let v = *r * vec3(local);
        Vector3::new(v.x, v.y, v.z)
    }

    /// Add a torque (N m) about primary joint j for the next step: on its child link about
    /// the joint's axis, the reaction on its parent link (a generalized force on that joint
    /// alone).
    pub fn add_joint_torque(&mut self, j: usize, torque: f64) {
        let (body, against, axis) = self.joint_axes[j];
        let u = self.body_axis(body, &axis) * torque;
        self.add_torque(body, &u);
        self.add_torque(against, &(-u));
    }

    /// Switch the rate correction ([`Self::correct_rates`]) on or off (off: rapier's own
    /// step, first-order accurate in the motion; for comparison).
    pub fn set_rate_correction(&mut self, on: bool) {
        self.rates.enabled = on;
    }

    /// The time step, s.
    pub fn dt(&self) -> f64 {
        self.physics.integration_parameters.dt
    }

    /// Add the generalized forces (N m) that move rapier's velocity-dependent forces to
    /// the instant of the step about to be taken, `dv_half` being the generalized rates'
    /// change over the step's first half (rad/s), from positions `p` and velocities `v`
    /// (the present state).
    ///
    /// rapier's positions are a leapfrog (`p' = p + dt v'`: the rates lag the positions by
    /// half a step), whose kick at the step's instant needs the forces at the rates of that
    /// instant, `v + dv_half`. rapier takes its velocity-dependent forces linearly
    /// implicitly instead, at the step's end rates `v + 2 dv_half` to first order: joint
    /// damping (`dt D` in its mass matrix) and the Coriolis, centrifugal and gyroscopic
    /// terms (`dt dF/dv`). The correction adds the difference on the joints: `D dv_half`
    /// for the URDF's joint dampers, and `c(q, v + dv_half) - c(q, v)`, c the Coriolis and
    /// centrifugal torques of the rigid-mesh model (the gears turning with the joints: the
    /// meshes' deflection rates are left out). The holding probes' springs and dampers stay
    /// implicit. Without it the joints' motion is first-order accurate in dt; what it
    /// leaves: docs/physics.md#rates-at-the-steps-instant.
    pub fn correct_rates(&mut self, p: &DVector<f64>, v: &DVector<f64>, dv_half: &DVector<f64>) {
        if !self.rates.enabled {
            return;
        }
        let n = self.rates.arm.dof();
        let joints = self.rates.change(
            &p.rows(0, n).into_owned(),
            &v.rows(0, n).into_owned(),
            &dv_half.rows(0, n).into_owned(),
        );
        let damping: Vec<f64> = self.rates.arm.joints.iter().map(|j| j.damping).collect();
        for (k, d) in damping.into_iter().enumerate() {
            let t = joints[k] + d * dv_half[k];
            if t != 0.0 {
                self.add_joint_torque(k, t);
            }
        }
    }

    /// Advance one step.
    pub fn step(&mut self) {
        self.physics.step();
    }

    /// Hold each primary joint j with a spring of `stiffness[j]` N m/rad about the angle
    /// `rest[j]` (rad), and add a viscous damper of `damping[i]` N m s/rad on every
    /// generalized coordinate i (order of [`Self::positions`]), integrated implicitly by
    /// rapier (its joint springs and joint damping): stiff against the links' own inertia,
    /// it stays stable at any step.
    pub fn hold_joints(&mut self, stiffness: &[f64], rest: &[f64], damping: &[f64]) {
        let joints: Vec<usize> = (0..stiffness.len()).collect();
        self.hold_coordinates(&joints, stiffness, rest);
        for (k, &c) in damping.iter().enumerate() {
            let l = self.coords[k];
            let dof = self.dof_of(l);
            self.multibody_mut(l).damping_mut()[dof] += c;
        }
    }

    /// Hold generalized coordinates `coords[i]` (order of [`Self::positions`]) with springs
    /// of `stiffness[i]` N m/rad about `rest[i]` rad, integrated implicitly by rapier.
    pub fn hold_coordinates(&mut self, coords: &[usize], stiffness: &[f64], rest: &[f64]) {
        for ((&k, &stiffness), &angle) in coords.iter().zip(stiffness).zip(rest) {
            let l = self.coords[k];
            let mb = self.multibody_mut(l);
            // The revolute joint's free axis is its local x, rapier's angular axis 3.
            mb.link_mut(l.id)
                .expect("link")
                .joint
                .set_spring(3, stiffness, angle);
        }
    }

    /// The URDF's joint damping on the primary joints, zero on gears.
    fn set_damping(&mut self, mech: &Mechanism) {
        let coords = self.coords.clone();
        let dofs: Vec<usize> = coords.iter().map(|&l| self.dof_of(l)).collect();
        for &l in &coords {
            let mb = self.multibody_mut(l);
            mb.damping_mut().fill(0.0);
        }
        for (k, joint) in mech.arm.joints.iter().enumerate() {
            let mb = self.multibody_mut(coords[k]);
            mb.damping_mut()[dofs[k]] = joint.damping;
        }
    }
}

impl World {
    /// Generalized positions (rad): primary joint angles, then free gears' angles
    /// relative to their bearing links.
    pub fn positions(&self) -> DVector<f64> {
        let angle =
            |l: MultibodyLinkId| self.multibody(l).link(l.id).expect("link").joint().coords()[3];
        DVector::from_vec(self.coords.iter().copied().map(angle).collect())
    }

    /// Set the generalized velocities (rad/s, order of [`Self::positions`]).
    pub fn set_velocities(&mut self, v: &DVector<f64>) {
        for k in 0..self.coords.len() {
            let l = self.coords[k];
            let dof = self.dof_of(l);
            self.multibody_mut(l).generalized_velocity_mut()[dof] = v[k];
        }
    }
}

/// Generalized positions of a freshly built [`World`]: the design posture, every free gear
/// at its laid-out angle (rad).
pub fn design_positions(mech: &Mechanism) -> DVector<f64> {
    let mut p = DVector::zeros(mech.arm.dof() + mech.train.free_gears().len());
    p.rows_mut(0, mech.posture.len())
        .copy_from_slice(&mech.posture);
    p
}

/// Index of gear g's own angle among the generalized coordinates (the n joints first,
/// then the free gears in train order); None for a gear fixed to its bearing link.
pub fn gear_coordinate(mech: &Mechanism, g: usize) -> Option<usize> {
    let gears = &mech.train.gears;
    (!gears[g].fixed).then(|| mech.arm.dof() + gears[..g].iter().filter(|x| !x.fixed).count())
}

/// Joint-space mass matrix of the whole tree at joint angles q: primary joints, then every
/// free gear's own angle (twists and spatial inertias about the world origin), kg m^2.
pub fn full_mass_matrix(mech: &Mechanism, q: &[f64]) -> nalgebra::DMatrix<f64> {
    let posed = mech.arm.pose(q);
    let n = mech.arm.dof();
    let size = n + mech.train.free_gears().len();
    let mut m = nalgebra::DMatrix::zeros(size, size);
    let mut add = |spatial: nalgebra::Matrix6<f64>, cols: Vec<(usize, nalgebra::Vector6<f64>)>| {
        let mut jac = nalgebra::DMatrix::zeros(6, size);
        for (c, s) in cols {
            jac.set_column(c, &s);
        }
        let s = nalgebra::DMatrix::from_fn(6, 6, |a, b| spatial[(a, b)]);
        m += jac.transpose() * s * &jac;
    };
    for i in 1..=n {
        add(
            mech.arm.links[i].inertial.spatial_at(&posed.link_poses[i]),
            (0..i).map(|j| (j, posed.twist(j))).collect(),
        );
    }
    for (g, gear) in mech.train.gears.iter().enumerate() {
        let pose = posed.link_poses[gear.bearing] * gear.origin.isometry();
        let mut cols: Vec<_> = (0..gear.bearing).map(|j| (j, posed.twist(j))).collect();
        if let Some(c) = gear_coordinate(mech, g) {
            cols.push((
                c,
                crate::arm::twist(&(pose.rotation * Vector3::z()), &pose.translation.vector),
            ));
        }
        add(gear.rigid_inertia().spatial_at(&pose), cols);
    }
    m
}

/// Apply motor torques (N m, about each rotor's axis; the stator takes the reaction).
pub fn apply_motor_torques(world: &mut World, train: &GearTrain, torques: &[f64]) {
    for (motor, &t) in train.motors.iter().zip(torques) {
        let u = world.body_axis(world.gears[motor.rotor], &Vector3::z());
        world.add_torque(world.gears[motor.rotor], &(u * t));
        world.add_torque(world.links[motor.stator], &(-(u * t)));
    }
}

impl World {
    /// Displace the generalized positions by `dp` (order of [`Self::positions`], rad).
    pub fn displace(&mut self, dp: &DVector<f64>) {
        let mut by_multibody: Vec<(MultibodyIndex, Vec<f64>)> = Vec::new();
        for (k, l) in self.coords.iter().copied().enumerate() {
            let dof = self.dof_of(l);
            let size = self.multibody(l).ndofs();
            let entry = match by_multibody.iter().position(|(m, _)| *m == l.multibody) {
                Some(i) => &mut by_multibody[i].1,
                None => {
                    by_multibody.push((l.multibody, vec![0.0; size]));
                    &mut by_multibody.last_mut().expect("pushed").1
                }
            };
            entry[dof] = dp[k];
        }
        for (index, disp) in by_multibody {
            let mb = self
                .physics
                .multibody_joints
                .get_multibody_mut(index)
                .expect("multibody");
            mb.apply_displacements(&disp);
            mb.forward_kinematics(&self.physics.bodies, false);
            mb.update_rigid_bodies(&mut self.physics.bodies, true);
        }
    }
}
