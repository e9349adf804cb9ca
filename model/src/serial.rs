//! Any serial arm of up to [`MAX_JOINTS`] joints, each a row of a standard
//! Denavit–Hartenberg table (SPEC §9) or a URDF joint (an origin and an
//! axis): forward kinematics, the geometric
//! Jacobian of a frame fixed to the flange, and the dynamics
//! M(q) q̈ + c(q, q̇) + g(q) + B q̇ = u by recursive Newton–Euler.
//!
//! Vectors and matrices have the fixed size of the largest arm, with the
//! entries past the arm's n joints zero (M's padding is the identity, so a
//! Cholesky factorisation of the whole 7 × 7 matrix solves the n × n
//! system): nothing here allocates, so the same code can serve a 1 kHz
//! loop.

use nalgebra::{
    Isometry3, IsometryMatrix3, Matrix3, Rotation3, SMatrix, SVector, Translation3, UnitQuaternion,
    Vector3,
};

use crate::arm::ArmParams;

/// Most joints an arm may have (a 7-axis arm).
pub const MAX_JOINTS: usize = 7;

/// A joint-space vector: the first n entries are the arm's.
pub type JointVector = SVector<f64, MAX_JOINTS>;
/// A joint-space matrix: the top-left n × n block is the arm's.
pub type JointMatrix = SMatrix<f64, MAX_JOINTS, MAX_JOINTS>;
/// A geometric Jacobian: rows 0–2 linear, 3–5 angular velocity (world
/// frame), one column per joint.
pub type Jacobian6 = SMatrix<f64, 6, MAX_JOINTS>;

/// What a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// About z of the previous frame: q is θ.
    Revolute,
    /// Along z of the previous frame: q is d.
    Prismatic,
}

/// Where a joint sits on the link before it, and how it moves the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Geometry {
    /// A row of a standard DH table: A_i = Rz(θ) Tz(d) Tx(a) Rx(α), with θ
    /// = q + `offset` for a revolute joint and d = q + `offset` + d for a
    /// prismatic one.
    Dh {
        /// Link length a (m).
        a: f64,
        /// Link twist α (rad).
        alpha: f64,
        /// Link offset d (m; the fixed part for a revolute joint).
        d: f64,
        /// Joint offset: added to q before it is used (rad or m).
        offset: f64,
    },
    /// A URDF joint: A_i = origin · (rotation about, or translation along,
    /// `axis` by q) · after, with `after` the fixed joints that follow it
    /// on the chain up to the tip (the identity but for the last joint).
    Axis {
        /// The joint frame in the previous link's frame (URDF `<origin>`).
        origin: Isometry3<f64>,
        /// The joint's axis in its own frame (URDF `<axis>`, unit length).
        axis: nalgebra::Unit<Vector3<f64>>,
        /// The fixed transform from the moved frame to this link's frame.
        after: Isometry3<f64>,
    },
}

/// One joint, the link it moves and its inertial parameters. Frame i is
/// the frame of link i: frame i = frame i − 1 · A_i(q_i).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Where the joint sits and how it moves.
    pub geometry: Geometry,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the link's own frame (m).
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, in the link's frame (kg m²).
    pub inertia: Matrix3<f64>,
    /// Viscous friction at the joint (N m s/rad or N s/m).
    pub friction: f64,
    /// Motor inertia reflected through the gears, J_m G² (kg m²): added to
    /// M's diagonal.
    pub armature: f64,
}

impl Link {
    /// A massless link of a standard DH table (fill in the rest).
    pub fn dh(kind: JointKind, a: f64, alpha: f64, d: f64, offset: f64) -> Self {
        Self {
            kind,
            geometry: Geometry::Dh {
                a,
                alpha,
                d,
                offset,
            },
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
            friction: 0.0,
            armature: 0.0,
        }
    }

    /// The link transform A_i(q).
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        quaternion_iso(&self.transform_with(q, twist_of(self)))
    }

    /// [`Link::transform`] with (cos α, sin α) given, its rotation a
    /// matrix (see [`Frames`]): Rz(θ) Rx(α) written out, one sine and
    /// cosine per call.
    fn transform_with(&self, q: f64, (ca, sa): (f64, f64)) -> IsometryMatrix3<f64> {
        match self.geometry {
            Geometry::Dh { a, d, offset, .. } => {
                let (theta, d) = match self.kind {
                    JointKind::Revolute => (q + offset, d),
                    JointKind::Prismatic => (offset, q + offset + d),
                };
                let (s, c) = theta.sin_cos();
                // Rz(θ) Tz(d) Tx(a) Rx(α): the origin moves by d along z
                // and by a along the rotated x.
                let r = Matrix3::new(c, -s * ca, s * sa, s, c * ca, -c * sa, 0.0, sa, ca);
                IsometryMatrix3::from_parts(
                    Translation3::new(a * c, a * s, d),
                    Rotation3::from_matrix_unchecked(r),
                )
            }
            Geometry::Axis {
                origin,
                axis,
                after,
            } => matrix_iso(&origin) * motion_matrix(self.kind, &axis, q) * matrix_iso(&after),
        }
    }

    /// A point of this joint's axis and its direction, in the world, given
    /// the previous link's frame `prev`.
    fn axis_in(&self, prev: &IsometryMatrix3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        match self.geometry {
            // z of the previous frame, through its origin.
            Geometry::Dh { .. } => (
                prev.translation.vector,
                prev.rotation.matrix().column(2).into_owned(),
            ),
            Geometry::Axis { origin, axis, .. } => {
                let j = prev * matrix_iso(&origin);
                (j.translation.vector, j.rotation * axis.into_inner())
            }
        }
    }

    /// The same link with its lengths scaled by `factor`.
    fn scaled(&self, factor: f64) -> Self {
        let geometry = match self.geometry {
            Geometry::Dh {
                a,
                alpha,
                d,
                offset,
            } => Geometry::Dh {
                a: a * factor,
                alpha,
                d: d * factor,
                offset,
            },
            Geometry::Axis {
                mut origin,
                axis,
                mut after,
            } => {
                origin.translation.vector *= factor;
                after.translation.vector *= factor;
                Geometry::Axis {
                    origin,
                    axis,
                    after,
                }
            }
        };
        Self { geometry, ..*self }
    }
}

/// A joint's motion by q: a rotation about `axis` (revolute) or a
/// translation along it (prismatic).
pub fn motion(kind: JointKind, axis: &nalgebra::Unit<Vector3<f64>>, q: f64) -> Isometry3<f64> {
    match kind {
        JointKind::Revolute => Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(axis, q),
        ),
        JointKind::Prismatic => Isometry3::from_parts(
            Translation3::from(axis.into_inner() * q),
            UnitQuaternion::identity(),
        ),
    }
}

/// (cos α, sin α) of a DH link's twist; (1, 0) for a URDF joint.
fn twist_of(l: &Link) -> (f64, f64) {
    match l.geometry {
        Geometry::Dh { alpha, .. } => {
            let (s, c) = alpha.sin_cos();
            (c, s)
        }
        Geometry::Axis { .. } => (1.0, 0.0),
    }
}

/// [`twist_of`] each link, (1, 0) past them.
fn twists_of(links: &[Link]) -> [(f64, f64); MAX_JOINTS] {
    let mut t = [(1.0, 0.0); MAX_JOINTS];
    for (t, l) in t.iter_mut().zip(links) {
        *t = twist_of(l);
    }
    t
}

/// `i` with its rotation as a matrix.
pub fn matrix_iso(i: &Isometry3<f64>) -> IsometryMatrix3<f64> {
    IsometryMatrix3::from_parts(i.translation, i.rotation.to_rotation_matrix())
}

/// `i` with its rotation as a unit quaternion.
pub fn quaternion_iso(i: &IsometryMatrix3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        i.translation,
        UnitQuaternion::from_rotation_matrix(&i.rotation),
    )
}

/// [`motion`] with its rotation as a matrix.
fn motion_matrix(
    kind: JointKind,
    axis: &nalgebra::Unit<Vector3<f64>>,
    q: f64,
) -> IsometryMatrix3<f64> {
    match kind {
        JointKind::Revolute => IsometryMatrix3::from_parts(
            Translation3::identity(),
            Rotation3::from_axis_angle(axis, q),
        ),
        JointKind::Prismatic => IsometryMatrix3::from_parts(
            Translation3::from(axis.into_inner() * q),
            Rotation3::identity(),
        ),
    }
}

/// What depends on q alone, computed once for every use at that q: the
/// frames, joint axes, link rotations and world inertias the Newton–Euler
/// recursion reads.
#[derive(Debug, Clone, Copy)]
pub struct Posed {
    /// World poses of frames 0 … n.
    pub frames: Frames,
    /// The axis of joint i + 1 (world): z of frame i on a DH arm.
    axes: [Vector3<f64>; MAX_JOINTS],
    /// A point on the axis of joint i + 1 (frame i's origin on a DH arm),
    /// and last the origin of frame n: the points the recursion moves
    /// its accelerations and moments between.
    points: [Vector3<f64>; MAX_JOINTS + 1],
    /// Each link's centre of mass relative to the next point, in the world.
    com_offset: [Vector3<f64>; MAX_JOINTS],
    /// Each link's inertia about its centre of mass, in the world.
    inertia: [Matrix3<f64>; MAX_JOINTS],
}

/// A serial arm: its links from the base outwards, where its base stands,
/// and gravity.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialArm {
    links: Vec<Link>,
    /// (cos α, sin α) of each link: constant, so taken once.
    twists: [(f64, f64); MAX_JOINTS],
    /// Pose of the base frame (frame 0) in the world.
    pub base: Isometry3<f64>,
    /// Gravity in the world frame (m/s²), e.g. (0, 0, −9.81).
    pub gravity: Vector3<f64>,
}

/// The world poses of frames 0 … n (frame 0 the base), their rotations
/// as matrices: the dynamics read each link's rotation as a matrix (its
/// world inertia) and rotate vectors with it, which a matrix does in fewer
/// operations than a quaternion.
pub type Frames = [IsometryMatrix3<f64>; MAX_JOINTS + 1];

impl SerialArm {
    /// An arm of `links` (1 to [`MAX_JOINTS`]); None for more or none.
    pub fn new(links: Vec<Link>, base: Isometry3<f64>, gravity: Vector3<f64>) -> Option<Self> {
        (1..=MAX_JOINTS).contains(&links.len()).then(|| Self {
            twists: twists_of(&links),
            links,
            base,
            gravity,
        })
    }

    /// The same arm with every link length a and offset d scaled by
    /// `factor` (a kinematic calibration error; the inertia is kept).
    pub fn with_lengths_scaled(&self, factor: f64) -> Self {
        let links = self.links.iter().map(|l| l.scaled(factor)).collect();
        Self {
            links,
            twists: self.twists,
            base: self.base,
            gravity: self.gravity,
        }
    }

    /// Number of joints.
    pub fn n(&self) -> usize {
        self.links.len()
    }

    /// The links.
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// World poses of frames 0 … n at `q` (entries past n repeat frame n).
    pub fn frames(&self, q: &JointVector) -> Frames {
        let mut f = [matrix_iso(&self.base); MAX_JOINTS + 1];
        for (i, l) in self.links.iter().enumerate() {
            f[i + 1] = f[i] * l.transform_with(q[i], self.twists[i]);
        }
        for i in self.n() + 1..=MAX_JOINTS {
            f[i] = f[self.n()];
        }
        f
    }

    /// World pose of the flange (frame n).
    pub fn flange(&self, q: &JointVector) -> Isometry3<f64> {
        quaternion_iso(&self.frames(q)[self.n()])
    }

    /// Geometric Jacobian of a frame fixed to the flange at `tool` (its pose
    /// in the flange frame): [v; ω] = J q̇, both in the world frame, v the
    /// velocity of the tool frame's origin.
    pub fn jacobian(&self, q: &JointVector, tool: &Isometry3<f64>) -> Jacobian6 {
        self.jacobian_of(&self.frames(q), tool)
    }

    /// [`SerialArm::jacobian`] from the frames already computed at q.
    pub fn jacobian_of(&self, f: &Frames, tool: &Isometry3<f64>) -> Jacobian6 {
        let p = (f[self.n()] * matrix_iso(tool)).translation.vector;
        let mut j = Jacobian6::zeros();
        for (i, l) in self.links.iter().enumerate() {
            // Joint i + 1 moves about (or along) its axis z through o.
            let (o, z) = l.axis_in(&f[i]);
            let (v, w) = match l.kind {
                JointKind::Revolute => (z.cross(&(p - o)), z),
                JointKind::Prismatic => (z, Vector3::zeros()),
            };
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&w);
        }
        j
    }

    /// Joint positions that put the frame `tool` (its pose in the flange
    /// frame) at `goal` in the world, by damped Newton steps from `seed`:
    /// the solution nearest the seed, or None when 100 steps do not bring
    /// the pose error below 1e-10 (m and rad).
    pub fn inverse_kinematics(
        &self,
        goal: &Isometry3<f64>,
        tool: &Isometry3<f64>,
        seed: &JointVector,
    ) -> Option<JointVector> {
        let mut q = *seed;
        for _ in 0..100 {
            let at = self.flange(&q) * tool;
            let dp = goal.translation.vector - at.translation.vector;
            let dr = (goal.rotation * at.rotation.inverse()).scaled_axis();
            let e = nalgebra::Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
            if e.norm() < 1e-10 {
                return Some(q);
            }
            let j = self.jacobian(&q, tool);
            // Damped least squares: the columns past n are zero, so they
            // stay untouched, and a redundant or short arm still steps.
            let jjt = j * j.transpose() + nalgebra::Matrix6::identity() * 1e-12;
            let step = j.transpose() * jjt.cholesky()?.solve(&e);
            q += step;
        }
        None
    }

    /// What the dynamics read at `q`, computed once.
    pub fn posed(&self, q: &JointVector) -> Posed {
        let frames = self.frames(q);
        let n = self.n();
        let mut p = Posed {
            frames,
            axes: [Vector3::zeros(); MAX_JOINTS],
            points: [frames[n].translation.vector; MAX_JOINTS + 1],
            com_offset: [Vector3::zeros(); MAX_JOINTS],
            inertia: [Matrix3::zeros(); MAX_JOINTS],
        };
        for (i, l) in self.links.iter().enumerate() {
            (p.points[i], p.axes[i]) = l.axis_in(&frames[i]);
        }
        for (i, l) in self.links.iter().enumerate() {
            // On a DH arm the next point is frame i + 1's origin, and the
            // second term is exactly zero.
            p.com_offset[i] = frames[i + 1].rotation * l.com
                + (frames[i + 1].translation.vector - p.points[i + 1]);
            let rot = frames[i + 1].rotation.matrix();
            p.inertia[i] = rot * l.inertia * rot.transpose();
        }
        p
    }

    /// Inverse dynamics by recursive Newton–Euler in the world frame: the
    /// joint forces that give accelerations `qdd` at (`q`, `qd`), with
    /// gravity when `with_gravity`, the armature J_m G² q̈ included,
    /// friction not.
    pub fn rne(
        &self,
        q: &JointVector,
        qd: &JointVector,
        qdd: &JointVector,
        with_gravity: bool,
    ) -> JointVector {
        self.rne_posed(&self.posed(q), qd, qdd, with_gravity)
    }

    /// [`SerialArm::rne`] at a pose already computed.
    pub fn rne_posed(
        &self,
        pose: &Posed,
        qd: &JointVector,
        qdd: &JointVector,
        with_gravity: bool,
    ) -> JointVector {
        let n = self.n();
        let pts = &pose.points;
        // Outward: angular velocity and acceleration of each link, the
        // linear acceleration of its frame's origin, and the force and
        // moment its motion needs. Gravity enters as an upward acceleration
        // of the base.
        let mut w = Vector3::zeros();
        let mut wd = Vector3::zeros();
        let mut a_o = if with_gravity {
            -self.gravity
        } else {
            Vector3::zeros()
        };
        let mut force = [Vector3::zeros(); MAX_JOINTS];
        let mut moment = [Vector3::zeros(); MAX_JOINTS];
        let mut com = [Vector3::zeros(); MAX_JOINTS];
        for (i, l) in self.links.iter().enumerate() {
            let z = pose.axes[i];
            let d = pts[i + 1] - pts[i];
            match l.kind {
                JointKind::Revolute => {
                    let w_prev = w;
                    w += z * qd[i];
                    wd += z * qdd[i] + w_prev.cross(&(z * qd[i]));
                    a_o += wd.cross(&d) + w.cross(&w.cross(&d));
                }
                JointKind::Prismatic => {
                    a_o += wd.cross(&d)
                        + w.cross(&w.cross(&d))
                        + 2.0 * w.cross(&(z * qd[i]))
                        + z * qdd[i];
                }
            }
            let r = pose.com_offset[i];
            com[i] = pts[i + 1] + r;
            let a_c = a_o + wd.cross(&r) + w.cross(&w.cross(&r));
            let inertia = &pose.inertia[i];
            force[i] = l.mass * a_c;
            moment[i] = inertia * wd + w.cross(&(inertia * w));
        }
        // Inward: the force and moment (about point i, on joint i + 1's
        // axis) that link i − 1 exerts on link i, projected on the joint's
        // axis.
        let mut tau = JointVector::zeros();
        let mut f_next = Vector3::zeros();
        let mut n_next = Vector3::zeros();
        for i in (0..n).rev() {
            let o = pts[i];
            let o_next = pts[i + 1];
            let n_i =
                n_next + (o_next - o).cross(&f_next) + moment[i] + (com[i] - o).cross(&force[i]);
            let f_i = f_next + force[i];
            let z = pose.axes[i];
            let l = &self.links[i];
            tau[i] = match l.kind {
                JointKind::Revolute => n_i.dot(&z),
                JointKind::Prismatic => f_i.dot(&z),
            } + l.armature * qdd[i];
            f_next = f_i;
            n_next = n_i;
        }
        tau
    }

    /// The inertia matrix M(q), armature on its diagonal; the identity past
    /// the arm's joints.
    pub fn mass_matrix(&self, q: &JointVector) -> JointMatrix {
        self.mass_matrix_posed(&self.posed(q))
    }

    /// [`SerialArm::mass_matrix`] at a pose already computed, by the
    /// composite-rigid-body algorithm in the world frame: with S_i the
    /// motion of joint i (ω = z_i, and the velocity o_i × z_i of the body
    /// point at the world origin; (0, z_i) for a prismatic joint) and
    /// I^c_k the spatial inertia of links k … n about the world origin,
    /// M_ij = S_iᵀ I^c_max(i,j) S_j, the armature on the diagonal.
    pub fn mass_matrix_posed(&self, pose: &Posed) -> JointMatrix {
        let n = self.n();
        let pts = &pose.points;
        // Links j … n: mass, first moment m c and rotational inertia about
        // the world origin, J_O = Σ I_c − m [c]×², summed from the tip.
        let (mut mass, mut moment, mut j_o) = (0.0, Vector3::zeros(), Matrix3::zeros());
        let mut m = JointMatrix::identity();
        for j in (0..n).rev() {
            let l = &self.links[j];
            let c = pts[j + 1] + pose.com_offset[j];
            let cx = c.cross_matrix();
            mass += l.mass;
            moment += l.mass * c;
            j_o += pose.inertia[j] - l.mass * cx * cx;
            let z = pose.axes[j];
            let (w, v) = match l.kind {
                JointKind::Revolute => (z, pts[j].cross(&z)),
                JointKind::Prismatic => (Vector3::zeros(), z),
            };
            // The force I^c_j S_j: about the origin, and linear.
            let torque = j_o * w + moment.cross(&v);
            let force = mass * v - moment.cross(&w);
            for i in 0..=j {
                let zi = pose.axes[i];
                let mij = match self.links[i].kind {
                    JointKind::Revolute => zi.dot(&torque) + pts[i].cross(&zi).dot(&force),
                    JointKind::Prismatic => zi.dot(&force),
                };
                m[(i, j)] = mij;
                m[(j, i)] = mij;
            }
            m[(j, j)] += l.armature;
        }
        m
    }

    /// M by n Newton–Euler passes at rest without gravity, column j for
    /// q̈ = e_j: the reference the composite-rigid-body algorithm is tested
    /// against.
    #[cfg(test)]
    fn mass_matrix_by_columns(&self, q: &JointVector) -> JointMatrix {
        let pose = self.posed(q);
        let mut m = JointMatrix::identity();
        for j in 0..self.n() {
            let mut e = JointVector::zeros();
            e[j] = 1.0;
            let col = self.rne_posed(&pose, &JointVector::zeros(), &e, false);
            for i in 0..self.n() {
                m[(i, j)] = col[i];
            }
        }
        m
    }

    /// Coriolis and centrifugal forces c(q, q̇) = C(q, q̇) q̇.
    pub fn coriolis(&self, q: &JointVector, qd: &JointVector) -> JointVector {
        self.rne(q, qd, &JointVector::zeros(), false)
    }

    /// Gravity forces g(q) (what the motors must give to hold the arm).
    pub fn gravity_torque(&self, q: &JointVector) -> JointVector {
        let zero = JointVector::zeros();
        self.rne(q, &zero, &zero, true)
    }

    /// Viscous friction B q̇.
    pub fn friction_torque(&self, qd: &JointVector) -> JointVector {
        let mut t = JointVector::zeros();
        for (i, l) in self.links.iter().enumerate() {
            t[i] = l.friction * qd[i];
        }
        t
    }

    /// Everything but the inertial term: c + B q̇ + g.
    pub fn bias_torque(&self, q: &JointVector, qd: &JointVector) -> JointVector {
        self.bias_torque_posed(&self.posed(q), qd)
    }

    /// [`SerialArm::bias_torque`] at a pose already computed.
    pub fn bias_torque_posed(&self, pose: &Posed, qd: &JointVector) -> JointVector {
        self.rne_posed(pose, qd, &JointVector::zeros(), true) + self.friction_torque(qd)
    }

    /// Computed torque u = M(q) q̈ + c + B q̇ + g: the joint forces that give
    /// accelerations `qdd`, friction included.
    pub fn computed_torque(
        &self,
        q: &JointVector,
        qd: &JointVector,
        qdd: &JointVector,
    ) -> JointVector {
        self.computed_torque_posed(&self.posed(q), qd, qdd)
    }

    /// [`SerialArm::computed_torque`] at a pose already computed.
    pub fn computed_torque_posed(
        &self,
        pose: &Posed,
        qd: &JointVector,
        qdd: &JointVector,
    ) -> JointVector {
        self.mass_matrix_posed(pose) * qdd + self.bias_torque_posed(pose, qd)
    }

    /// Joint accelerations q̈ = M⁻¹ (u − c − B q̇ − g); None when M is not
    /// positive definite (parameters that describe no physical arm).
    pub fn forward_dynamics(
        &self,
        q: &JointVector,
        qd: &JointVector,
        u: &JointVector,
    ) -> Option<JointVector> {
        self.forward_dynamics_posed(&self.posed(q), qd, u)
    }

    /// [`SerialArm::forward_dynamics`] at a pose already computed.
    pub fn forward_dynamics_posed(
        &self,
        pose: &Posed,
        qd: &JointVector,
        u: &JointVector,
    ) -> Option<JointVector> {
        let mut rhs = u - self.bias_torque_posed(pose, qd);
        for i in self.n()..MAX_JOINTS {
            rhs[i] = 0.0;
        }
        crate::linalg::spd_solve(&self.mass_matrix_posed(pose), &rhs, self.n())
    }

    /// One RK4 step of length `dt` from (`q`, `qd`) with the joint forces
    /// `u` held over it; None when M is singular on the way.
    pub fn rk4_step(
        &self,
        q: &JointVector,
        qd: &JointVector,
        u: &JointVector,
        dt: f64,
    ) -> Option<(JointVector, JointVector)> {
        self.rk4_step_from(&self.posed(q), q, qd, u, dt)
    }

    /// [`SerialArm::rk4_step`] with the pose at `q` already computed
    /// (`pose` is [`SerialArm::posed`] of `q`).
    pub fn rk4_step_from(
        &self,
        pose: &Posed,
        q: &JointVector,
        qd: &JointVector,
        u: &JointVector,
        dt: f64,
    ) -> Option<(JointVector, JointVector)> {
        let f = |q: &JointVector, qd: &JointVector| Some((*qd, self.forward_dynamics(q, qd, u)?));
        let (k1q, k1v) = (*qd, self.forward_dynamics_posed(pose, qd, u)?);
        let (k2q, k2v) = f(&(q + 0.5 * dt * k1q), &(qd + 0.5 * dt * k1v))?;
        let (k3q, k3v) = f(&(q + 0.5 * dt * k2q), &(qd + 0.5 * dt * k2v))?;
        let (k4q, k4v) = f(&(q + dt * k3q), &(qd + dt * k3v))?;
        Some((
            q + dt / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q),
            qd + dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
        ))
    }

    /// The paper's planar two-link arm as a DH table: z out of the plane,
    /// gravity along −y, each link's centre of mass `lc` from its joint.
    pub fn planar_two_link(p: &ArmParams) -> Self {
        let link = |i: usize| Link {
            mass: p.m[i],
            // Frame i sits at the link's far end, x along the link.
            com: Vector3::new(p.lc[i] - p.l[i], 0.0, 0.0),
            inertia: Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, p.inertia[i])),
            friction: p.friction[i],
            armature: 0.0,
            ..Link::dh(JointKind::Revolute, p.l[i], 0.0, 0.0, 0.0)
        };
        let links = vec![link(0), link(1)];
        Self {
            twists: twists_of(&links),
            links,
            base: Isometry3::identity(),
            gravity: Vector3::new(0.0, -p.gravity, 0.0),
        }
    }

    /// Corke's Puma 560 (the robotics toolbox's `models.DH.Puma560` as
    /// published on PyPI, standard DH, after Corke and Armstrong-Hélouvry
    /// 1994, with the shoulder 0.67183 m above the mounting surface): its links,
    /// the motors' inertia J_m G² on M's diagonal, friction off, gravity
    /// −9.81 m/s² along the world's z.
    pub fn puma560() -> Self {
        use std::f64::consts::FRAC_PI_2;
        let link =
            |a: f64, alpha: f64, d: f64, m: f64, r: [f64; 3], i: [f64; 3], jm: f64, g: f64| Link {
                mass: m,
                com: Vector3::from(r),
                inertia: Matrix3::from_diagonal(&Vector3::from(i)),
                friction: 0.0,
                armature: jm * g * g,
                ..Link::dh(JointKind::Revolute, a, alpha, d, 0.0)
            };
        let links = vec![
            link(
                0.0,
                FRAC_PI_2,
                0.67183,
                0.0,
                [0.0; 3],
                [0.0, 0.35, 0.0],
                200e-6,
                -62.6111,
            ),
            link(
                0.4318,
                0.0,
                0.0,
                17.4,
                [-0.3638, 0.006, 0.2275],
                [0.13, 0.524, 0.539],
                200e-6,
                107.815,
            ),
            link(
                0.0203,
                -FRAC_PI_2,
                0.15005,
                4.8,
                [-0.0203, -0.0141, 0.070],
                [0.066, 0.086, 0.0125],
                200e-6,
                -53.7063,
            ),
            link(
                0.0,
                FRAC_PI_2,
                0.4318,
                0.82,
                [0.0, 0.019, 0.0],
                [1.8e-3, 1.3e-3, 1.8e-3],
                33e-6,
                76.0364,
            ),
            link(
                0.0,
                -FRAC_PI_2,
                0.0,
                0.34,
                [0.0; 3],
                [0.3e-3, 0.4e-3, 0.3e-3],
                33e-6,
                71.923,
            ),
            link(
                0.0,
                0.0,
                0.0,
                0.09,
                [0.0, 0.0, 0.032],
                [0.15e-3, 0.15e-3, 0.04e-3],
                33e-6,
                76.686,
            ),
        ];
        Self {
            twists: twists_of(&links),
            links,
            base: Isometry3::identity(),
            gravity: Vector3::new(0.0, 0.0, -9.81),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    fn set_offset(l: &mut Link, v: f64) {
        if let Geometry::Dh { offset, .. } = &mut l.geometry {
            *offset = v;
        }
    }

    /// The Puma with a prismatic third joint, joint offsets, friction and
    /// a base off the origin: where the world-frame algebra could slip.
    fn odd_puma() -> SerialArm {
        let mut links = SerialArm::puma560().links().to_vec();
        links[2].kind = JointKind::Prismatic;
        set_offset(&mut links[2], 0.3);
        set_offset(&mut links[4], 0.2);
        links[3].friction = 0.4;
        let base = Isometry3::new(Vector3::new(0.4, -1.1, 0.7), Vector3::new(0.3, -0.2, 0.9));
        SerialArm::new(links, base, Vector3::new(0.0, 0.0, -9.81)).unwrap()
    }

    /// A DH arm written with URDF joints instead: A_i = P_i M(q) Q_i (P
    /// the joint offset's Rz, M the motion, Q = Tz(d) Tx(a) Rx(α)) becomes
    /// origin_i = Q_{i−1} P_i, a motion about or along z, and the last
    /// link's Q as `after`; each link's frame is then frame i · Q_i⁻¹, so
    /// its centre of mass and inertia move with it. The joint axes no
    /// longer pass through the frames' origins.
    fn as_axis_joints(arm: &SerialArm) -> SerialArm {
        let split = |l: &Link| -> (Isometry3<f64>, Isometry3<f64>) {
            let Geometry::Dh {
                a,
                alpha,
                d,
                offset,
            } = l.geometry
            else {
                unreachable!()
            };
            let (theta, d) = match l.kind {
                JointKind::Revolute => (offset, d),
                JointKind::Prismatic => (offset, offset + d),
            };
            let p = Isometry3::rotation(Vector3::z() * theta);
            let q = Isometry3::translation(0.0, 0.0, d)
                * Isometry3::translation(a, 0.0, 0.0)
                * Isometry3::rotation(Vector3::x() * alpha);
            (p, q)
        };
        let n = arm.n();
        let mut prev_q = Isometry3::identity();
        let mut links = Vec::new();
        for (i, l) in arm.links().iter().enumerate() {
            let (p, q) = split(l);
            let last = i + 1 == n;
            // The link's own frame is frame i · Q⁻¹, but for the last one.
            let to_own = if last { Isometry3::identity() } else { q };
            let rot = to_own.rotation.to_rotation_matrix();
            links.push(Link {
                geometry: Geometry::Axis {
                    origin: prev_q * p,
                    axis: Vector3::z_axis(),
                    after: if last { q } else { Isometry3::identity() },
                },
                com: (to_own * nalgebra::Point3::from(l.com)).coords,
                inertia: rot.matrix() * l.inertia * rot.matrix().transpose(),
                ..*l
            });
            prev_q = q;
        }
        SerialArm::new(links, arm.base, arm.gravity).unwrap()
    }

    /// The same arm as DH rows and as URDF joints: the same flange, the
    /// same Jacobian and the same dynamics, to rounding.
    #[test]
    fn urdf_joints_give_the_dh_arm_they_describe() {
        for dh in [SerialArm::puma560(), odd_puma()] {
            let ax = as_axis_joints(&dh);
            let tool = Isometry3::translation(0.01, 0.02, 0.05);
            for (q, qd) in states(dh.n()) {
                let (a, b) = (dh.flange(&q), ax.flange(&q));
                assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
                assert!((a.rotation.inverse() * b.rotation).angle() < 1e-12);
                let dj = dh.jacobian(&q, &tool) - ax.jacobian(&q, &tool);
                assert!(dj.abs().max() < 1e-12, "J {dj}");
                let dm = dh.mass_matrix(&q) - ax.mass_matrix(&q);
                assert!(dm.abs().max() < 1e-11, "M {dm}");
                let dc = dh.bias_torque(&q, &qd) - ax.bias_torque(&q, &qd);
                assert!(dc.abs().max() < 1e-10, "c + g {dc}");
                let qdd = qd * 0.7;
                let dr = dh.rne(&q, &qd, &qdd, true) - ax.rne(&q, &qd, &qdd, true);
                assert!(dr.abs().max() < 1e-10, "rne {dr}");
            }
        }
    }

    fn jv(v: &[f64]) -> JointVector {
        let mut q = JointVector::zeros();
        q.as_mut_slice()[..v.len()].copy_from_slice(v);
        q
    }

    /// States spread over the workspace, with velocities.
    fn states(n: usize) -> Vec<(JointVector, JointVector)> {
        (0..8)
            .map(|k| {
                let q: Vec<f64> = (0..n)
                    .map(|i| ((k * 7 + i * 3) as f64 * 0.61).sin() * 2.0)
                    .collect();
                let qd: Vec<f64> = (0..n)
                    .map(|i| ((k * 5 + i) as f64 * 1.3).cos() * 1.5)
                    .collect();
                (jv(&q), jv(&qd))
            })
            .collect()
    }

    /// The composite-rigid-body M equals the Newton–Euler columns on the
    /// Puma, and on an arm with a prismatic joint, offsets and a base off
    /// the origin (where the world-frame spatial algebra could slip).
    #[test]
    fn the_composite_rigid_body_mass_matrix_is_the_newton_euler_one() {
        let (puma, odd) = (SerialArm::puma560(), odd_puma());
        let axis = as_axis_joints(&odd);
        for arm in [puma, odd, axis] {
            for (q, _) in states(arm.n()) {
                let (crba, rne) = (arm.mass_matrix(&q), arm.mass_matrix_by_columns(&q));
                let err = (crba - rne).abs().max() / rne.abs().max();
                assert!(err < 1e-13, "relative {err}\n{crba}\n{rne}");
                assert_eq!(crba, crba.transpose());
            }
        }
    }

    #[test]
    fn the_planar_arm_as_a_dh_table_is_the_closed_form() {
        for p in [
            ArmParams::paper(),
            ArmParams::uniform_rods([0.7, 0.3], [3.0, 1.2], [0.2, 0.1], 9.81),
        ] {
            let dh = SerialArm::planar_two_link(&p);
            for (q, qd) in states(2) {
                let (q2, qd2) = (Vector2::new(q[0], q[1]), Vector2::new(qd[0], qd[1]));
                let m = dh.mass_matrix(&q);
                let want: Matrix2<f64> = p.mass_matrix(&q2);
                let c = dh.coriolis(&q, &qd);
                let g = dh.gravity_torque(&q);
                let want_c = p.coriolis(&q2, &qd2);
                let want_g = p.gravity_torque(&q2);
                for i in 0..2 {
                    for j in 0..2 {
                        assert!((m[(i, j)] - want[(i, j)]).abs() < 1e-12, "M{i}{j}");
                    }
                    assert!(
                        (c[i] - want_c[i]).abs() < 1e-12,
                        "c{i}: {} vs {}",
                        c[i],
                        want_c[i]
                    );
                    assert!(
                        (g[i] - want_g[i]).abs() < 1e-12,
                        "g{i}: {} vs {}",
                        g[i],
                        want_g[i]
                    );
                }
                let tip = dh.flange(&q).translation.vector;
                let want_tip = p.tip(&q2);
                assert!((tip.x - want_tip.x).abs() < 1e-12 && (tip.y - want_tip.y).abs() < 1e-12);
                let j = dh.jacobian(&q, &Isometry3::identity());
                let want_j = p.jacobian(&q2);
                for r in 0..2 {
                    for k in 0..2 {
                        assert!((j[(r, k)] - want_j[(r, k)]).abs() < 1e-12);
                    }
                }
            }
        }
    }

    /// ∂M/∂q_k by central differences.
    fn dm(arm: &SerialArm, q: &JointVector, k: usize) -> JointMatrix {
        let h = 1e-6;
        let (mut a, mut b) = (*q, *q);
        a[k] += h;
        b[k] -= h;
        (arm.mass_matrix(&a) - arm.mass_matrix(&b)) / (2.0 * h)
    }

    #[test]
    fn the_puma_mass_matrix_is_positive_definite_and_its_coriolis_term_skew() {
        let arm = SerialArm::puma560();
        let n = arm.n();
        for (q, qd) in states(n) {
            let m = arm.mass_matrix(&q);
            assert!(m.cholesky().is_some(), "M positive definite at {q}");
            for i in 0..n {
                for j in 0..n {
                    assert_eq!(m[(i, j)], m[(j, i)]);
                }
            }
            // The Christoffel C from M's derivatives: C q̇ must be the
            // recursion's c, and Ṁ − 2C skew-symmetric.
            let d: Vec<JointMatrix> = (0..n).map(|k| dm(&arm, &q, k)).collect();
            let mut c = JointMatrix::zeros();
            let mut mdot = JointMatrix::zeros();
            for k in 0..n {
                mdot += d[k] * qd[k];
                for j in 0..n {
                    for i in 0..n {
                        c[(k, j)] += 0.5 * (d[i][(k, j)] + d[j][(k, i)] - d[k][(i, j)]) * qd[i];
                    }
                }
            }
            let cq = c * qd;
            let rne_c = arm.coriolis(&q, &qd);
            for i in 0..n {
                assert!(
                    (cq[i] - rne_c[i]).abs() < 1e-6,
                    "c{i}: {} vs {}",
                    cq[i],
                    rne_c[i]
                );
            }
            let s = mdot - 2.0 * c;
            for i in 0..n {
                for j in 0..n {
                    assert!((s[(i, j)] + s[(j, i)]).abs() < 1e-6, "skew ({i}, {j})");
                }
            }
        }
    }

    #[test]
    fn every_jacobian_column_is_the_flange_motion_of_its_joint() {
        let arm = SerialArm::puma560();
        let tool = Isometry3::from_parts(
            Translation3::new(0.01, -0.02, 0.05),
            UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
        );
        for (q, _) in states(arm.n()) {
            let j = arm.jacobian(&q, &tool);
            let h = 1e-7;
            for k in 0..arm.n() {
                let (mut a, mut b) = (q, q);
                a[k] += h;
                b[k] -= h;
                let (ta, tb) = (arm.flange(&a) * tool, arm.flange(&b) * tool);
                let v = (ta.translation.vector - tb.translation.vector) / (2.0 * h);
                let w = (ta.rotation * tb.rotation.inverse()).scaled_axis() / (2.0 * h);
                for r in 0..3 {
                    assert!((j[(r, k)] - v[r]).abs() < 1e-6, "v{r} of joint {k}");
                    assert!((j[(r + 3, k)] - w[r]).abs() < 1e-6, "w{r} of joint {k}");
                }
            }
        }
    }

    #[test]
    fn forward_dynamics_inverts_the_recursion() {
        let arm = SerialArm::puma560();
        for (q, qd) in states(arm.n()) {
            let qdd = jv(&[0.3, -1.0, 2.0, 0.5, -0.7, 1.1]);
            let u = arm.rne(&q, &qd, &qdd, true) + arm.friction_torque(&qd);
            let back = arm
                .forward_dynamics(&q, &qd, &u)
                .expect("M positive definite");
            for i in 0..arm.n() {
                assert!((back[i] - qdd[i]).abs() < 1e-9, "q̈{i}");
            }
        }
    }

    #[test]
    fn an_arm_has_one_to_seven_joints() {
        let l = SerialArm::puma560().links()[1];
        assert!(SerialArm::new(vec![], Isometry3::identity(), Vector3::zeros()).is_none());
        assert!(SerialArm::new(vec![l; 8], Isometry3::identity(), Vector3::zeros()).is_none());
        assert_eq!(
            SerialArm::new(vec![l; 7], Isometry3::identity(), Vector3::zeros()).map(|a| a.n()),
            Some(7)
        );
    }

    #[test]
    fn inverse_kinematics_returns_to_a_known_pose() {
        let arm = SerialArm::puma560();
        let tool = Isometry3::from_parts(
            Translation3::new(0.01, -0.02, 0.05),
            UnitQuaternion::from_euler_angles(0.1, -0.05, 0.2),
        );
        let q = JointVector::from_column_slice(&[0.1, 0.7, 3.0, 0.2, 0.6, -0.3, 0.0]);
        let goal = arm.flange(&q) * tool;
        let mut seed = q;
        for i in 0..6 {
            seed[i] += 0.05 * (i as f64 - 2.5);
        }
        let back = arm.inverse_kinematics(&goal, &tool, &seed).unwrap();
        let at = arm.flange(&back) * tool;
        assert!((at.translation.vector - goal.translation.vector).norm() < 1e-10);
        assert!((at.rotation.inverse() * goal.rotation).angle() < 1e-10);
        assert!((back - q).norm() < 1e-8, "{back} vs {q}");
    }
}
