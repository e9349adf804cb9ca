//! A serial arm from a URDF file: the chain of joints from `base_link` to
//! `tip_link`, each moving link with everything rigidly attached to it.
//!
//! Fixed joints on the chain fold into the next moving joint's origin (or,
//! after the last one, into the transform to the tip); links hanging off
//! the chain by fixed joints are part of the link they hang on; joints off
//! the chain (fingers, grippers) are held at their zero position (the
//! nearest limit when zero is outside them) and their links are load of the
//! link they hang on. Links before the first moving joint stand with the
//! base. The file is read by `urdf-rs`.

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::serial::{Geometry, JointKind, Link, MAX_JOINTS};

/// One moving joint of the chain as the file gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    /// The joint's name in the file.
    pub name: String,
    /// The link it moves.
    pub child: String,
    /// Revolute (revolute or continuous) or prismatic.
    pub kind: JointKind,
    /// Position limits (rad or m); infinite for a continuous joint.
    pub lower: f64,
    /// Upper position limit (rad or m).
    pub upper: f64,
    /// Velocity limit (rad/s or m/s; infinite when not given).
    pub velocity: f64,
    /// Effort limit (N m or N; infinite when not given).
    pub effort: f64,
}

/// How a URDF joint below the base moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// A fixed joint.
    Fixed,
    /// Joint `index` of the chain.
    Chain(usize),
    /// A joint off the chain, held at `q`.
    Held(f64),
}

/// One joint of the file below the base, for drawing the whole robot:
/// child = parent · origin · motion about (or along) `axis`.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeJoint {
    /// The parent link's name.
    pub parent: String,
    /// The child link's name.
    pub child: String,
    /// URDF `<origin>`.
    pub origin: Isometry3<f64>,
    /// URDF `<axis>` (unit length; any for a fixed joint).
    pub axis: nalgebra::Unit<Vector3<f64>>,
    /// Revolute (revolute, continuous) or prismatic (ignored when fixed).
    pub kind: JointKind,
    /// How it moves.
    pub motion: Motion,
}

impl TreeJoint {
    /// The child link's pose in the parent link's frame with the chain at `q`.
    pub fn transform(&self, q: &[f64]) -> Isometry3<f64> {
        let v = match self.motion {
            Motion::Fixed => return self.origin,
            Motion::Chain(i) => q[i],
            Motion::Held(v) => v,
        };
        self.origin * crate::serial::motion(self.kind, &self.axis, v)
    }
}

/// The arm a URDF file describes between two of its links.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfChain {
    /// The link the arm stands on.
    pub base_link: String,
    /// Every joint below `base_link`, parents before children: what a
    /// viewer needs to place each of the file's links.
    pub tree: Vec<TreeJoint>,
    /// The moving links, base outwards, armature zero (the scenario gives it).
    pub links: Vec<Link>,
    /// Their joints.
    pub joints: Vec<ChainJoint>,
    /// The joints off the chain, held, and where: (name, position).
    pub held: Vec<(String, f64)>,
    /// What of the file is not modelled (Coulomb friction), one line each.
    pub notes: Vec<String>,
}

/// What is wrong with a URDF file: the element and what was expected.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfError {
    /// 1-based line, where known.
    pub line: Option<usize>,
    /// The element, e.g. `joint "elbow" <origin xyz>`.
    pub element: String,
    /// What was expected.
    pub message: String,
}

fn fail<T>(element: impl Into<String>, message: impl Into<String>) -> Result<T, UrdfError> {
    Err(UrdfError {
        line: None,
        element: element.into(),
        message: message.into(),
    })
}

/// A URDF `<origin xyz rpy>` (rpy: roll about x, then pitch about y, then
/// yaw about z, all about the fixed axes).
fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

/// The line of `needle` in `src` and the element it is in, with the
/// joint or link that holds it: `joint "elbow" <origin>`.
fn locate(src: &str, needle: &str) -> Option<(usize, String)> {
    let at = src.find(needle)?;
    let line = src[..at].lines().count().max(1);
    let before = &src[..at];
    let open = before.rfind('<')?;
    let tag: String = src[open + 1..]
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect();
    let owner = ["<joint", "<link"]
        .iter()
        .filter_map(|o| before.rfind(o).map(|i| (i, &o[1..])))
        .max()
        .and_then(|(i, kind)| {
            let rest = &src[i..at];
            let name = rest.split("name=\"").nth(1)?.split('"').next()?;
            Some(format!("{kind} \"{name}\" "))
        })
        .unwrap_or_default();
    Some((line, format!("{owner}<{tag}>")))
}

/// The parser's message, with the line and element of a bad value where
/// the message quotes it.
fn parse_error(src: &str, e: urdf_rs::UrdfError) -> UrdfError {
    let message = e.to_string();
    // urdf-rs quotes a bad vector as "… for [0 a 0]" and a bad number as
    // "… `x`"; find that text in the file.
    let quoted = message
        .rsplit_once(" for [")
        .and_then(|(_, r)| r.strip_suffix(']'))
        .map(|v| format!("\"{v}\""));
    if let Some((line, tag)) = quoted.as_deref().and_then(|q| locate(src, q)) {
        return UrdfError {
            line: Some(line),
            element: tag,
            message: format!(
                "expected numbers separated by spaces, got {}: {}",
                quoted.unwrap_or_default(),
                message.trim_start_matches("custom: ")
            ),
        };
    }
    // quick-xml and RustyXML give "Line: L, Column: C".
    let line = message
        .split_once("Line: ")
        .and_then(|(_, r)| r.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|l| l.parse().ok());
    UrdfError {
        line,
        element: "(file)".into(),
        message: format!("not a URDF file the parser reads: {message}"),
    }
}

/// The rigid body of a set of URDF links, in one frame: total mass, the
/// centre of mass and the inertia about it.
#[derive(Default)]
struct Body {
    mass: f64,
    first_moment: Vector3<f64>,
    /// Σ (I_c + m [c]×ᵀ[c]×): the inertia about the frame's origin.
    about_origin: Matrix3<f64>,
}

impl Body {
    /// Adds `link`, whose frame is at `at` in the body's frame.
    fn add(&mut self, link: &urdf_rs::Link, at: &Isometry3<f64>) {
        let i = &link.inertial;
        let m = i.mass.value;
        let frame = at * pose(&i.origin);
        let c = frame.translation.vector;
        let r = frame.rotation.to_rotation_matrix();
        let t = &i.inertia;
        let local = Matrix3::new(
            t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
        );
        let cx = c.cross_matrix();
        self.mass += m;
        self.first_moment += m * c;
        self.about_origin += r.matrix() * local * r.matrix().transpose() - m * cx * cx;
    }

    /// (mass, centre of mass, inertia about it).
    fn finish(&self) -> (f64, Vector3<f64>, Matrix3<f64>) {
        if self.mass <= 0.0 {
            return (0.0, Vector3::zeros(), self.about_origin);
        }
        let c = self.first_moment / self.mass;
        let cx = c.cross_matrix();
        (self.mass, c, self.about_origin + self.mass * cx * cx)
    }
}

/// The links and joints of a file, indexed.
struct Tree<'a> {
    links: HashMap<&'a str, &'a urdf_rs::Link>,
    /// The joint whose child each link is.
    parent: HashMap<&'a str, &'a urdf_rs::Joint>,
    /// The joints whose parent each link is.
    children: HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
}

impl<'a> Tree<'a> {
    fn new(robot: &'a urdf_rs::Robot) -> Result<Self, UrdfError> {
        let mut links = HashMap::new();
        for l in &robot.links {
            if links.insert(l.name.as_str(), l).is_some() {
                return fail(
                    format!("link \"{}\"", l.name),
                    "named twice: expected each link once",
                );
            }
        }
        let mut parent = HashMap::new();
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        for j in &robot.joints {
            for (role, l) in [("parent", &j.parent.link), ("child", &j.child.link)] {
                if !links.contains_key(l.as_str()) {
                    return fail(
                        format!("joint \"{}\" <{role} link>", j.name),
                        format!("no link named \"{l}\" in the file"),
                    );
                }
            }
            if let Some(other) = parent.insert(j.child.link.as_str(), j) {
                return fail(
                    format!("joint \"{}\" <child link>", j.name),
                    format!(
                        "link \"{}\" is already the child of joint \"{}\": a link has one parent (the file has a loop)",
                        j.child.link, other.name
                    ),
                );
            }
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        Ok(Self {
            links,
            parent,
            children,
        })
    }

    /// The joints from `base` to `tip`, base outwards.
    fn chain(&self, base: &str, tip: &str) -> Result<Vec<&'a urdf_rs::Joint>, UrdfError> {
        for (key, l) in [("arm.base_link", base), ("arm.tip_link", tip)] {
            if !self.links.contains_key(l) {
                let mut names: Vec<&str> = self.links.keys().copied().collect();
                names.sort_unstable();
                return fail(
                    key,
                    format!(
                        "no link named \"{l}\" in the file{}; its links: {}",
                        crate::names::did_you_mean(l, names.iter().copied()),
                        names.join(", ")
                    ),
                );
            }
        }
        let mut chain = Vec::new();
        let mut at = tip;
        while at != base {
            let Some(j) = self.parent.get(at) else {
                return fail(
                    "arm.tip_link",
                    format!(
                        "the chain up from \"{tip}\" stops at \"{at}\", which no joint has as its child (a missing joint?), before base_link \"{base}\": expected a chain of joints from base_link to tip_link"
                    ),
                );
            };
            if chain.len() > self.parent.len() {
                return fail("arm.tip_link", "the chain up from it never ends (a loop)");
            }
            chain.push(*j);
            at = j.parent.link.as_str();
        }
        chain.reverse();
        Ok(chain)
    }

    /// Adds to `body` the link `name` at `at` and, recursively, every link
    /// hanging on it but the chain's next joint `skip`; off-chain moving
    /// joints are held (and listed in `held`).
    fn gather(
        &self,
        name: &str,
        at: Isometry3<f64>,
        skip: Option<&str>,
        body: &mut Body,
        held: &mut Vec<(String, f64)>,
    ) {
        body.add(self.links[name], &at);
        for j in self.children.get(name).into_iter().flatten() {
            if Some(j.name.as_str()) == skip {
                continue;
            }
            let q = held_at(j);
            let mut motion = Isometry3::identity();
            if let Some(q) = q {
                held.push((j.name.clone(), q));
                if let Some(axis) = nalgebra::Unit::try_new(Vector3::from(*j.axis.xyz), 1e-12) {
                    motion = crate::serial::motion(kind_of(j), &axis, q);
                }
            }
            self.gather(
                &j.child.link,
                at * pose(&j.origin) * motion,
                None,
                body,
                held,
            );
        }
    }
}

/// A moving joint's kind: prismatic, or revolute (revolute, continuous).
fn kind_of(j: &urdf_rs::Joint) -> JointKind {
    if j.joint_type == urdf_rs::JointType::Prismatic {
        JointKind::Prismatic
    } else {
        JointKind::Revolute
    }
}

/// Where a joint off the chain is held: zero, or the nearer limit when
/// zero is outside them; None for a fixed joint.
fn held_at(j: &urdf_rs::Joint) -> Option<f64> {
    match j.joint_type {
        urdf_rs::JointType::Fixed => None,
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic => {
            Some(0.0_f64.clamp(j.limit.lower.min(j.limit.upper), j.limit.upper))
        }
        _ => Some(0.0),
    }
}

impl Tree<'_> {
    /// Every joint below `base`, parents first, with how it moves.
    fn below(&self, base: &str, path: &[&urdf_rs::Joint], moving: &[usize]) -> Vec<TreeJoint> {
        let mut out = Vec::new();
        let mut stack = vec![base];
        while let Some(link) = stack.pop() {
            for j in self.children.get(link).into_iter().flatten() {
                let on_chain = path.iter().position(|p| p.name == j.name);
                let motion = match (on_chain, held_at(j)) {
                    (_, None) => Motion::Fixed,
                    (Some(k), Some(_)) => {
                        Motion::Chain(moving.iter().position(|m| *m == k).unwrap_or(0))
                    }
                    (None, Some(q)) => Motion::Held(q),
                };
                let axis = Vector3::from(*j.axis.xyz);
                out.push(TreeJoint {
                    parent: j.parent.link.clone(),
                    child: j.child.link.clone(),
                    origin: pose(&j.origin),
                    axis: nalgebra::Unit::try_new(axis, 1e-12).unwrap_or(Vector3::z_axis()),
                    kind: kind_of(j),
                    motion,
                });
                stack.push(j.child.link.as_str());
            }
        }
        out
    }
}

/// Whether a link has geometry but no inertial: a mesh-only link.
fn mesh_only(l: &urdf_rs::Link) -> bool {
    let i = &l.inertial;
    let t = &i.inertia;
    (!l.visual.is_empty() || !l.collision.is_empty())
        && i.mass.value == 0.0
        && [t.ixx, t.iyy, t.izz, t.ixy, t.ixz, t.iyz] == [0.0; 6]
}

/// The link the arm stands on: `base`, or the file's one root link.
fn base_of<'a>(
    robot: &'a urdf_rs::Robot,
    tree: &Tree<'_>,
    base: Option<&'a str>,
) -> Result<&'a str, UrdfError> {
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !tree.parent.contains_key(l))
        .collect();
    let base = match (base, roots.as_slice()) {
        (Some(b), _) => b,
        (None, [root]) => root,
        (None, _) => {
            return fail(
                "arm.base_link",
                format!(
                    "the file has {} root links ({}): name the one the arm stands on",
                    roots.len(),
                    roots.join(", ")
                ),
            );
        }
    };
    Ok(base)
}

/// The chain's joints are of kinds an arm has, 1 to 7 of them move, and
/// none of its links is a mesh without inertia.
fn check_path(
    tree: &Tree<'_>,
    path: &[&urdf_rs::Joint],
    moving: usize,
    base: &str,
    tip: &str,
) -> Result<(), UrdfError> {
    for j in path {
        let kind = match j.joint_type {
            urdf_rs::JointType::Revolute
            | urdf_rs::JointType::Continuous
            | urdf_rs::JointType::Prismatic
            | urdf_rs::JointType::Fixed => continue,
            urdf_rs::JointType::Floating => "floating",
            urdf_rs::JointType::Planar => "planar",
            urdf_rs::JointType::Spherical => "spherical",
        };
        return fail(
            format!("joint \"{}\" type", j.name),
            format!(
                "a {kind} joint on the chain from \"{base}\" to \"{tip}\": expected revolute, continuous, prismatic or fixed"
            ),
        );
    }
    if !(1..=MAX_JOINTS).contains(&moving) {
        return fail(
            "arm.tip_link",
            format!(
                "the chain from \"{base}\" to \"{tip}\" has {} moving joints: expected 1 to {MAX_JOINTS}",
                moving
            ),
        );
    }
    for j in path {
        if let Some(l) = Some(tree.links[j.child.link.as_str()]).filter(|l| mesh_only(l)) {
            return fail(
                format!("link \"{}\" <inertial>", l.name),
                "the link has geometry but no <inertial> (a mesh-only link): expected its mass and inertia",
            );
        }
    }
    Ok(())
}

/// A moving joint's kind and position limits (infinite for a continuous
/// joint).
fn kind_and_limits(j: &urdf_rs::Joint) -> Result<(JointKind, f64, f64), UrdfError> {
    let element = |e: &str| format!("joint \"{}\" {e}", j.name);
    Ok(match &j.joint_type {
        urdf_rs::JointType::Continuous => (JointKind::Revolute, f64::NEG_INFINITY, f64::INFINITY),
        _ => {
            let l = &j.limit;
            if !(l.lower.is_finite() && l.upper.is_finite() && l.lower < l.upper) {
                return fail(
                    element("<limit lower upper>"),
                    format!(
                        "expected finite limits, lower below upper, got [{}, {}] (a joint without stops is type continuous)",
                        l.lower, l.upper
                    ),
                );
            }
            (kind_of(j), l.lower, l.upper)
        }
    })
}

/// The moving link of the chain's joint `k` and all that rides on it up to
/// the chain's next moving joint: mass, centre of mass and inertia in the
/// link's own frame (the last one in tip_link's), and the fixed transform
/// from the moved frame to the link's frame (tip_link's after the last
/// joint, the identity before).
fn moving_body(
    tree: &Tree<'_>,
    path: &[&urdf_rs::Joint],
    k: usize,
    last: bool,
    held: &mut Vec<(String, f64)>,
) -> (f64, Vector3<f64>, Matrix3<f64>, Isometry3<f64>) {
    let j = path[k];
    // The moving link and all that rides on it up to the chain's next
    // joint, in the link's own frame; the last one in tip_link's.
    let next = path[k + 1..]
        .iter()
        .find(|j| j.joint_type != urdf_rs::JointType::Fixed)
        .map(|j| j.name.as_str());
    let mut body = Body::default();
    let first_on_chain = path[k + 1..].first().map(|j| j.name.as_str());
    tree.gather(
        &j.child.link,
        Isometry3::identity(),
        first_on_chain,
        &mut body,
        held,
    );
    // The chain's own fixed links up to the next moving joint.
    let mut at = Isometry3::identity();
    let mut after = Isometry3::identity();
    for f in path[k + 1..]
        .iter()
        .take_while(|f| Some(f.name.as_str()) != next)
    {
        at *= pose(&f.origin);
        let skip = path
            .iter()
            .skip_while(|p| p.name != f.name)
            .nth(1)
            .map(|p| p.name.as_str());
        let mut part = Body::default();
        tree.gather(&f.child.link, at, skip, &mut part, held);
        body.mass += part.mass;
        body.first_moment += part.first_moment;
        body.about_origin += part.about_origin;
        if last {
            after = at;
        }
    }
    let (mass, mut com, mut inertia) = body.finish();
    if last {
        // Into tip_link's frame.
        let back = after.inverse();
        com = (back * Point3::from(com)).coords;
        let r = back.rotation.to_rotation_matrix();
        inertia = r.matrix() * inertia * r.matrix().transpose();
    }
    (mass, com, inertia, after)
}

/// The arm of `src` (a URDF file's text) from `base` (default: the
/// file's root link) to `tip`.
pub fn chain(src: &str, base: Option<&str>, tip: &str) -> Result<UrdfChain, UrdfError> {
    let robot = urdf_rs::read_from_string(src).map_err(|e| parse_error(src, e))?;
    let tree = Tree::new(&robot)?;
    let base = base_of(&robot, &tree, base)?;
    let path = tree.chain(base, tip)?;
    let moving: Vec<usize> = (0..path.len())
        .filter(|&k| path[k].joint_type != urdf_rs::JointType::Fixed)
        .collect();
    check_path(&tree, &path, moving.len(), base, tip)?;
    let mut out = UrdfChain {
        base_link: base.to_string(),
        tree: tree.below(base, &path, &moving),
        links: Vec::new(),
        joints: Vec::new(),
        held: Vec::new(),
        notes: Vec::new(),
    };
    // The fixed joints passed since the last moving one.
    let mut fixed = Isometry3::identity();
    for (k, j) in path.iter().enumerate() {
        if j.joint_type == urdf_rs::JointType::Fixed {
            fixed *= pose(&j.origin);
            continue;
        }
        let last = moving.last() == Some(&k);
        let element = |e: &str| format!("joint \"{}\" {e}", j.name);
        let Some(axis) = nalgebra::Unit::try_new(Vector3::from(*j.axis.xyz), 1e-9) else {
            return fail(element("<axis xyz>"), "expected a non-zero axis");
        };
        let (kind, lower, upper) = kind_and_limits(j)?;
        let positive = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
        let (mass, com, inertia, after) = moving_body(&tree, &path, k, last, &mut out.held);
        if let Some(d) = j.dynamics.as_ref()
            && d.friction != 0.0
        {
            out.notes.push(format!(
                "joint \"{}\": <dynamics friction=\"{}\"> (Coulomb friction) is not modelled",
                j.name, d.friction
            ));
        }
        out.links.push(Link {
            kind,
            geometry: Geometry::Axis {
                origin: fixed * pose(&j.origin),
                axis,
                after,
            },
            mass,
            com,
            inertia: 0.5 * (inertia + inertia.transpose()),
            friction: j.dynamics.as_ref().map_or(0.0, |d| d.damping),
            armature: 0.0,
        });
        out.joints.push(ChainJoint {
            name: j.name.clone(),
            child: j.child.link.clone(),
            kind,
            lower,
            upper,
            velocity: positive(j.limit.velocity),
            effort: positive(j.limit.effort),
        });
        fixed = Isometry3::identity();
    }
    Ok(out)
}
