//! The mechanism in rapier (rapier3d-f64): one reduced-coordinate multibody with every
//! primary link and every gear as a link, revolute joints with the URDF's damping (zero by
//! default, not rapier's 0.1), the base fixed. Forces between bodies (meshes, motors) are
//! applied as world torques on the bodies each step.
//!
//! Generalized coordinates: the primary joints' angles (rad), then every free gear's angle
//! relative to its bearing link about its own axis (the gear frame's z).

use crate::geartrain::GearTrain;
use crate::mechanism::Mechanism;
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

fn mass_properties(m: f64, com: &Vector3<f64>, inertia: &nalgebra::Matrix3<f64>) -> MassProperties {
    let i = inertia;
    let mat = Matrix::from_cols(
        Vector::new(i[(0, 0)], i[(1, 0)], i[(2, 0)]),
        Vector::new(i[(0, 1)], i[(1, 1)], i[(2, 1)]),
        Vector::new(i[(0, 2)], i[(1, 2)], i[(2, 2)]),
    );
    MassProperties::with_inertia_matrix(vec3(com), m, mat)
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
        let mut world = World {
            physics,
            links,
            gears,
            coords,
        };
        // Start at posture q: rapier's joint coordinates start at zero (the URDF's zero).
        let mut dp = DVector::zeros(world.coords.len());
        dp.rows_mut(0, q.len()).copy_from_slice(q);
        world.displace(&dp);
        world.set_damping(mech);
        world
    }

    fn multibody(&self, link: MultibodyLinkId) -> &Multibody {
        self.physics
            .multibody_joints
            .get_multibody(link.multibody)
            .expect("multibody")
    }

    /// Index of a link's coordinate in its multibody's generalized vectors. (rapier keeps
    /// assembly ids crate-private; a link's velocity view starts there.)
    fn dof_of(&self, link: MultibodyLinkId) -> usize {
        let mb = self.multibody(link);
        let all = mb.generalized_velocity();
        let own = mb.joint_velocity(mb.link(link.id).expect("link"));
        (own.as_ptr() as usize - all.as_ptr() as usize) / std::mem::size_of::<f64>()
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

    /// Advance one step.
    pub fn step(&mut self) {
        self.physics.step();
    }

    /// The URDF's joint damping on the primary joints, zero on gears.
    fn set_damping(&mut self, mech: &Mechanism) {
        let coords = self.coords.clone();
        let dofs: Vec<usize> = coords.iter().map(|&l| self.dof_of(l)).collect();
        for l in &coords {
            let mb = self
                .physics
                .multibody_joints
                .get_multibody_mut(l.multibody)
                .expect("multibody");
            mb.damping_mut().fill(0.0);
        }
        for (k, joint) in mech.arm.joints.iter().enumerate() {
            let mb = self
                .physics
                .multibody_joints
                .get_multibody_mut(coords[k].multibody)
                .expect("multibody");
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
        for (k, l) in self.coords.iter().copied().enumerate() {
            let dof = self.dof_of(l);
            let mb = self
                .physics
                .multibody_joints
                .get_multibody_mut(l.multibody)
                .expect("multibody");
            mb.generalized_velocity_mut()[dof] = v[k];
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

/// One mesh as it runs: which coordinates give its gears' rotations relative to the carrier.
#[derive(Clone, Debug)]
struct MeshRuntime {
    gears: (usize, usize),
    carrier: usize,
    /// alpha_g/c = own coordinate (if free) + coeff . theta, for gears a and b.
    coeff: (Vec<f64>, Vec<f64>),
    /// Generalized index of each gear's own coordinate, if free.
    own: (Option<usize>, Option<usize>),
    /// alpha at the reference state (the mesh centred in its backlash band).
    alpha0: (f64, f64),
    element: MeshElement,
}

/// The meshes and motors of a mechanism as force elements acting on a [`World`].
#[derive(Clone, Debug)]
pub struct DriveTrain {
    meshes: Vec<MeshRuntime>,
    n: usize,
}

use crate::drive::{MeshElement, MeshLoad};

impl DriveTrain {
    /// Force elements for the mechanism, the reference state being the generalized
    /// positions `p0` (every mesh centred in its backlash band there).
    pub fn new(
        mech: &Mechanism,
        p0: &DVector<f64>,
    ) -> Result<DriveTrain, crate::geartrain::LayoutError> {
        let n = mech.arm.dof();
        let theta0: Vec<f64> = p0.iter().take(n).copied().collect();
        let posed = mech.arm.pose(&theta0);
        let own = |g: usize| gear_coordinate(mech, g);
        let mut meshes = Vec::new();
        for m in &mech.train.meshes {
            let (ga, gb) = (m.a.0, m.b.0);
            let ca = crate::geartrain::bearing_relative_to_carrier(
                &mech.arm,
                &posed,
                &mech.train,
                ga,
                m.carrier,
            )?;
            let cb = crate::geartrain::bearing_relative_to_carrier(
                &mech.arm,
                &posed,
                &mech.train,
                gb,
                m.carrier,
            )?;
            let rb = mech.train.gears[gb].wheels[m.b.1].pitch_radius();
            // Damping from the damping ratio of the two gears' axial inertias on the line of action.
            let damping = 2.0 * m.damping_ratio * (m.stiffness * mech.train.mesh_inertia(m)).sqrt();
            let element = MeshElement {
                ratio: m.ratio,
                radius_b: rb,
                backlash: m.backlash,
                stiffness: m.stiffness,
                damping,
            };
            let mut rt = MeshRuntime {
                gears: (ga, gb),
                carrier: m.carrier,
                coeff: (ca, cb),
                own: (own(ga), own(gb)),
                alpha0: (0.0, 0.0),
                element,
            };
            rt.alpha0 = (
                relative(&rt.coeff.0, rt.own.0, p0, n),
                relative(&rt.coeff.1, rt.own.1, p0, n),
            );
            meshes.push(rt);
        }
        Ok(DriveTrain { meshes, n })
    }

    /// Loads of every mesh for generalized positions and velocities.
    pub fn loads(&self, p: &DVector<f64>, v: &DVector<f64>) -> Vec<MeshLoad> {
        self.meshes
            .iter()
            .map(|m| {
                let a = relative(&m.coeff.0, m.own.0, p, self.n) - m.alpha0.0;
                let b = relative(&m.coeff.1, m.own.1, p, self.n) - m.alpha0.1;
                let (ra, rb) = (
                    relative(&m.coeff.0, m.own.0, v, self.n),
                    relative(&m.coeff.1, m.own.1, v, self.n),
                );
                m.element.load(a, b, ra, rb)
            })
            .collect()
    }

    /// Elastic energy stored in the meshes, J.
    pub fn energy(&self, p: &DVector<f64>) -> f64 {
        self.meshes
            .iter()
            .map(|m| {
                m.element.energy(
                    relative(&m.coeff.0, m.own.0, p, self.n) - m.alpha0.0,
                    relative(&m.coeff.1, m.own.1, p, self.n) - m.alpha0.1,
                )
            })
            .sum()
    }

    /// Apply mesh loads to the world: each gear about its axis, the opposite sum on the
    /// carrier (no net torque).
    pub fn apply(&self, world: &mut World, loads: &[MeshLoad]) {
        for (m, l) in self.meshes.iter().zip(loads) {
            let ua = world.body_axis(world.gears[m.gears.0], &Vector3::z());
            let ub = world.body_axis(world.gears[m.gears.1], &Vector3::z());
            let (ta, tb) = (ua * l.torque_a, ub * l.torque_b);
            world.add_torque(world.gears[m.gears.0], &ta);
            world.add_torque(world.gears[m.gears.1], &tb);
            world.add_torque(world.links[m.carrier], &(-(ta + tb)));
        }
    }
}

/// A gear's rotation (or rate) relative to a carrier from generalized positions (or velocities).
fn relative(coeff: &[f64], own: Option<usize>, p: &DVector<f64>, n: usize) -> f64 {
    let joints: f64 = coeff.iter().zip(p.iter().take(n)).map(|(c, x)| c * x).sum();
    joints + own.map_or(0.0, |i| p[i])
}

impl DriveTrain {
    /// Highest mesh frequency (rad/s): `sqrt(k / m_eff)` over the meshes, with m_eff the two
    /// gears' axial inertias reduced to the line of action.
    pub fn highest_mesh_frequency(&self, mech: &Mechanism) -> f64 {
        mech.train
            .meshes
            .iter()
            .map(|m| (m.stiffness / mech.train.mesh_inertia(m)).sqrt())
            .fold(0.0, f64::max)
    }
}

impl World {
    /// The drive's forces for the next step: the last step's torques cleared, then the
    /// meshes' `loads` and the motors' `torques` (N m about each rotor's axis).
    pub fn apply_drive(
        &mut self,
        drive: &DriveTrain,
        train: &GearTrain,
        loads: &[MeshLoad],
        torques: &[f64],
    ) {
        self.reset_torques();
        drive.apply(self, loads);
        apply_motor_torques(self, train, torques);
    }
}

/// Apply motor torques (N m, about each rotor's axis; the stator takes the reaction).
pub fn apply_motor_torques(world: &mut World, train: &GearTrain, torques: &[f64]) {
    for (motor, &t) in train.motors.iter().zip(torques) {
        let u = world.body_axis(world.gears[motor.rotor], &Vector3::z());
        world.add_torque(world.gears[motor.rotor], &(u * t));
        world.add_torque(world.links[motor.stator], &(-(u * t)));
    }
}

/// Generalized gravity torques on the primary joints (N m) for gravity `g` (m/s^2, world),
/// gears moving with their bearing links: `sum m J_v^T g` over links and gears.
pub fn gravity_torques(mech: &Mechanism, q: &[f64], g: &Vector3<f64>) -> DVector<f64> {
    let posed = mech.arm.pose(q);
    let n = mech.arm.dof();
    let mut tau = DVector::zeros(n);
    let mut add = |mass: f64, c: Vector3<f64>, upto: usize| {
        for j in 0..upto {
            tau[j] += posed.axes[j].cross(&(c - posed.points[j])).dot(&(g * mass));
        }
    };
    for i in 1..=n {
        let l = &mech.arm.links[i].inertial;
        add(
            l.mass,
            (posed.link_poses[i] * nalgebra::Point3::from(l.com)).coords,
            i,
        );
    }
    for gear in &mech.train.gears {
        let c = (posed.link_poses[gear.bearing] * gear.origin.isometry())
            .translation
            .vector;
        add(gear.mass, c, gear.bearing);
    }
    tau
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

/// Static mesh forces (N, along each line of action) when the motors apply `xi` (N m) and
/// the arm is held: each gear body's mesh torques balance the motor torque on it.
pub fn static_mesh_forces(mech: &Mechanism, xi: &[f64]) -> Vec<f64> {
    mesh_forces(mech, xi, &vec![0.0; mech.train.gears.len()])
}

/// Mesh forces (N, along each line of action) when the motors apply `xi` (N m) and every
/// gear g needs `inertia_torque[g]` (N m about its axis, `J_g alpha_g`) for its own
/// acceleration: walking each line from its rotor, a gear's mesh torques balance the torque
/// it receives less what its own inertia takes.
pub fn mesh_forces(mech: &Mechanism, xi: &[f64], inertia_torque: &[f64]) -> Vec<f64> {
    let t = &mech.train;
    let mut force = vec![0.0; t.meshes.len()];
    for (k, motor) in t.motors.iter().enumerate() {
        // Torque on the current driving body from everything before it, less its inertia.
        let mut torque_in = xi[k] - inertia_torque[motor.rotor];
        let mut body = motor.rotor;
        for (i, m) in t
            .meshes
            .iter()
            .enumerate()
            .filter(|(_, m)| m.line == motor.line)
        {
            assert_eq!(m.a.0, body, "meshes of a line are in drive order");
            let rb = t.gears[m.b.0].wheels[m.b.1].pitch_radius();
            // Balance on gear a: torque_in + f rb ratio = 0.
            force[i] = -torque_in / (rb * m.ratio);
            // Torque the mesh puts on gear b: -f rb.
            torque_in = -force[i] * rb - inertia_torque[m.b.0];
            body = m.b.0;
        }
    }
    force
}

/// Each gear's angular rate about its own axis (absolute, rigid meshes) per joint rate at
/// joint angles q: rows gears, columns joints (rad/s per rad/s). Its own spin relative to
/// its bearing link (`relative`, from [`crate::geartrain::gear_rates`] at q) plus the
/// bearing link's rotation about the gear's axis.
pub fn gear_spin_rates(
    mech: &Mechanism,
    q: &[f64],
    relative: nalgebra::DMatrix<f64>,
) -> nalgebra::DMatrix<f64> {
    let posed = mech.arm.pose(q);
    let mut c = relative;
    for (g, gear) in mech.train.gears.iter().enumerate() {
        let u = (posed.link_poses[gear.bearing] * gear.origin.isometry()).rotation * Vector3::z();
        for j in 0..gear.bearing {
            c[(g, j)] += posed.axes[j].dot(&u);
        }
    }
    c
}

/// Gear angles (relative to their laid-out angles, generalized-position order) that put
/// every mesh at its static deflection for `forces`: `delta = f/c + sign(f) b/2`, solved
/// from each line's fixed last gear back to its rotor.
pub fn preload_displacement(mech: &Mechanism, forces: &[f64]) -> DVector<f64> {
    let n = mech.arm.dof();
    let t = &mech.train;
    let free = t.free_gears();
    let mut angle = vec![0.0; t.gears.len()];
    for (i, m) in t.meshes.iter().enumerate().rev() {
        let rb = t.gears[m.b.0].wheels[m.b.1].pitch_radius();
        let delta = forces[i] / m.stiffness + forces[i].signum() * m.backlash / 2.0;
        // delta = rb (q_b - ratio q_a)
        angle[m.a.0] = (angle[m.b.0] - delta / rb) / m.ratio;
    }
    let mut dp = DVector::zeros(n + free.len());
    for (c, &g) in free.iter().enumerate() {
        dp[n + c] = angle[g];
    }
    dp
}

impl DriveTrain {
    /// Stiffness matrix of the meshes in contact (N m/rad, generalized coordinates):
    /// `sum_m k_m g_m g_m^T`, `g_m = d delta_m / d p`.
    pub fn stiffness_matrix(&self, size: usize) -> nalgebra::DMatrix<f64> {
        let mut k = nalgebra::DMatrix::zeros(size, size);
        for m in &self.meshes {
            let e = &m.element;
            let mut g = DVector::zeros(size);
            for j in 0..self.n {
                g[j] = e.radius_b * (m.coeff.1[j] - e.ratio * m.coeff.0[j]);
            }
            if let Some(i) = m.own.1 {
                g[i] += e.radius_b;
            }
            if let Some(i) = m.own.0 {
                g[i] -= e.radius_b * e.ratio;
            }
            k += &g * g.transpose() * e.stiffness;
        }
        k
    }

    /// Natural frequencies (rad/s, ascending) of the drive with every mesh in contact at
    /// joint angles q: `K v = w^2 M v`. The first n are the arm's free motions (zero).
    pub fn natural_frequencies(&self, mech: &Mechanism, q: &[f64]) -> Vec<f64> {
        let m = full_mass_matrix(mech, q);
        let k = self.stiffness_matrix(m.nrows());
        let l = m
            .cholesky()
            .expect("the mass matrix is positive definite")
            .l();
        let l_inv = l.clone().try_inverse().expect("invertible");
        let a = &l_inv * k * l_inv.transpose();
        let mut w: Vec<f64> = a
            .symmetric_eigen()
            .eigenvalues
            .iter()
            .map(|&v| v.max(0.0).sqrt())
            .collect();
        w.sort_by(f64::total_cmp);
        w
    }
}
