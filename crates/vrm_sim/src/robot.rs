//! Robot kinds and their kinematics: planar arm, SCARA, mobile robot and CRS A465.
//!
//! Each robot maps a configuration `q` (one value per *moving* joint, radians for
//! revolute joints, metres for the mobile robot's x and y) to a [`Pose`]: the bodies to
//! draw (with their colour and the link they belong to) and the tracked points fixed on
//! each moving link.
//!
//! # CRS A465
//! Standard Denavit–Hartenberg chain built from the A465's published lengths (CRS
//! Robotics A465 specifications: shoulder height d1 = 330 mm, upper arm a2 = 305 mm,
//! forearm d4 = 330 mm, wrist to flange d6 = 76 mm; 711 mm reach from the shoulder):
//!
//! | i | θ_i        | d_i | a_i | α_i  |
//! |---|------------|-----|-----|------|
//! | 1 | q1         | d1  | 0   | −90° |
//! | 2 | q2 − 90°   | 0   | a2  | 0    |
//! | 3 | q3 + 90°   | 0   | 0   | +90° |
//! | 4 | q4         | d4  | 0   | −90° |
//! | 5 | q5         | 0   | 0   | +90° |
//! | 6 | q6         | d6  | 0   | 0    |
//!
//! The offsets make `q = 0` the arm pointing straight up (shoulder, elbow, wrist centre
//! and flange on the vertical through the base); positive shoulder and elbow angles tilt
//! the arm towards +x for waist 0 (rotation about +y), positive waist turns it about +z.
//! The shoulder's small lateral offset on the real arm is ignored (a close approximation).
//! Drawn links (capsules): column base→shoulder (link 0), upper arm shoulder→elbow
//! (link 1), forearm elbow→wrist centre (link 2), wrist+gripper wrist centre→tool tip
//! (link 3, tool tip = flange + `tool_length` along the flange z axis).

use std::f64::consts::PI;

use crate::math::{wrap_angle, Iso3, V2, V3};
use crate::obstacles::Shape2;
use crate::scenario::{ArmSpec, CrsSpec, LookSpec, MobileSpec, RobotSpec};

/// How a joint moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointKind {
    /// Revolute and fully rotating: values are taken modulo 2π, interpolation goes the
    /// shortest way round, samples lie in `[-π, π)`.
    Continuous,
    /// Revolute within `[min, max]` radians.
    Revolute {
        /// Lower limit, radians.
        min: f64,
        /// Upper limit, radians.
        max: f64,
    },
    /// Prismatic (a position in metres) within `[min, max]`.
    Prismatic {
        /// Lower limit, metres.
        min: f64,
        /// Upper limit, metres.
        max: f64,
    },
}

impl JointKind {
    /// `(min, max)` of the joint's samples.
    #[must_use]
    pub fn range(&self) -> (f64, f64) {
        match *self {
            Self::Continuous => (-PI, PI),
            Self::Revolute { min, max } | Self::Prismatic { min, max } => (min, max),
        }
    }

    /// The value a fraction `t` of the way from `a` to `b`.
    #[must_use]
    pub fn interpolate(&self, a: f64, b: f64, t: f64) -> f64 {
        match self {
            Self::Continuous => a + wrap_angle(b - a) * t,
            _ => a + (b - a) * t,
        }
    }

    /// Distance travelled from `a` to `b` (shortest way round for continuous joints).
    #[must_use]
    pub fn travel(&self, a: f64, b: f64) -> f64 {
        match self {
            Self::Continuous => wrap_angle(b - a).abs(),
            _ => (b - a).abs(),
        }
    }
}

/// A moving joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Joint name (as in `sensor_msgs/JointState`).
    pub name: String,
    /// How it moves.
    pub kind: JointKind,
}

/// A planar body: a shape with a colour, belonging to a moving link or static (`None`).
#[derive(Clone, Debug, PartialEq)]
pub struct Body2 {
    /// The shape in world coordinates.
    pub shape: Shape2,
    /// Flat colour.
    pub color: [u8; 3],
    /// Moving link index, `None` for static parts (a base disc).
    pub link: Option<u16>,
}

/// A 3-D body: a capsule with a colour.
#[derive(Clone, Debug, PartialEq)]
pub struct Body3 {
    /// One end of the axis.
    pub a: V3,
    /// The other end.
    pub b: V3,
    /// Radius.
    pub r: f64,
    /// Flat colour.
    pub color: [u8; 3],
    /// Moving link index.
    pub link: Option<u16>,
}

/// Where the robot is at one configuration.
#[derive(Clone, Debug, PartialEq)]
pub enum Pose {
    /// A planar robot; bodies in draw order (later on top).
    Planar {
        /// Bodies in draw order.
        bodies: Vec<Body2>,
        /// Tracked points `(link, world point)`, link-major.
        points: Vec<(u16, V2)>,
    },
    /// A 3-D robot.
    Spatial {
        /// Capsules.
        bodies: Vec<Body3>,
        /// Tracked points `(link, world point)` on the link axes, link-major.
        points: Vec<(u16, V3)>,
    },
}

#[derive(Clone, Debug, PartialEq)]
enum Model {
    Arm(ArmSpec),
    Mobile(MobileSpec),
    Crs {
        spec: CrsSpec,
        /// Per DH joint: `Some(index into q)` when moving, else the fixed angle.
        map: [Result<usize, f64>; 6],
    },
}

/// What a scenario's look changes in the robot's bodies: one colour for every link,
/// joint covers in another, and the decal only with markers.
#[derive(Clone, Debug, PartialEq)]
struct BodyLook {
    link_color: [u8; 3],
    cover_color: [u8; 3],
    cover_scale: f64,
    markers: bool,
}

/// Half the length of a 3-D joint cover's axis over the radius of its link: the cover
/// is a drum (a capsule along the joint axis) that sticks out of the link on both sides.
const COVER_HALF_LENGTH: f64 = 0.5;

/// A robot's kinematics and drawing.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    joints: Vec<Joint>,
    model: Model,
    points_per_link: usize,
    look: Option<BodyLook>,
}

fn deg_limits(l: [f64; 2]) -> JointKind {
    JointKind::Revolute { min: l[0].to_radians(), max: l[1].to_radians() }
}

impl Robot {
    /// Builds the robot of a (validated) specification.
    #[must_use]
    pub fn from_spec(spec: &RobotSpec, points_per_link: usize) -> Self {
        let (joints, model) = match spec {
            RobotSpec::Planar(a) | RobotSpec::Scara(a) => (
                a.links
                    .iter()
                    .map(|l| Joint {
                        name: l.joint.clone(),
                        kind: l.limits_deg.map_or(JointKind::Continuous, deg_limits),
                    })
                    .collect(),
                Model::Arm(a.clone()),
            ),
            RobotSpec::Mobile(m) => {
                let names = m.joint_names.clone().unwrap_or_else(|| {
                    let mut n = vec!["x".to_owned(), "y".to_owned()];
                    if m.rotates {
                        n.push("theta".to_owned());
                    }
                    n
                });
                let mut joints = vec![
                    Joint {
                        name: names[0].clone(),
                        kind: JointKind::Prismatic { min: m.x_limits[0], max: m.x_limits[1] },
                    },
                    Joint {
                        name: names[1].clone(),
                        kind: JointKind::Prismatic { min: m.y_limits[0], max: m.y_limits[1] },
                    },
                ];
                if m.rotates {
                    joints.push(Joint {
                        name: names[2].clone(),
                        kind: m.theta_limits_deg.map_or(JointKind::Continuous, deg_limits),
                    });
                }
                (joints, Model::Mobile(m.clone()))
            }
            RobotSpec::CrsA465(c) => {
                let mut joints = Vec::new();
                let mut map = [Err(0.0); 6];
                for (i, j) in c.joints.iter().enumerate().take(6) {
                    match j.fixed_deg {
                        Some(f) => map[i] = Err(f.to_radians()),
                        None => {
                            map[i] = Ok(joints.len());
                            joints.push(Joint { name: j.name.clone(), kind: deg_limits(j.limits_deg) });
                        }
                    }
                }
                (joints, Model::Crs { spec: c.clone(), map })
            }
        };
        Self { joints, model, points_per_link, look: None }
    }

    /// The robot as a look draws it: every link in `link_color`, joint covers (bodies of
    /// the link after the joint, so they move, occlude and collide with it) in
    /// `joint_cover_color`, and no decal unless the look keeps markers.
    #[must_use]
    pub fn with_look(mut self, look: Option<&LookSpec>) -> Self {
        self.look = look.map(|l| BodyLook {
            link_color: l.link_color,
            cover_color: l.joint_cover_color,
            cover_scale: l.joint_cover_scale,
            markers: l.markers,
        });
        self
    }

    /// The moving joints, in configuration order.
    #[must_use]
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// True for 3-D robots.
    #[must_use]
    pub fn is_spatial(&self) -> bool {
        matches!(self.model, Model::Crs { .. })
    }

    fn q(&self, q: &[f64], i: usize) -> f64 {
        debug_assert_eq!(q.len(), self.joints.len(), "configuration has the wrong length");
        q.get(i).copied().unwrap_or(0.0)
    }

    fn fractions(&self) -> impl Iterator<Item = f64> + '_ {
        let n = self.points_per_link;
        (0..n).map(move |i| (i as f64 + 0.5) / n as f64)
    }

    /// The six DH joint angles (moving ones from `q`, fixed ones from the scenario) of a
    /// CRS A465; `None` for other robots.
    #[must_use]
    pub fn crs_joint_angles(&self, q: &[f64]) -> Option<[f64; 6]> {
        if let Model::Crs { map, .. } = &self.model {
            let mut out = [0.0; 6];
            for (o, m) in out.iter_mut().zip(map) {
                *o = match m {
                    Ok(i) => self.q(q, *i),
                    Err(f) => *f,
                };
            }
            Some(out)
        } else {
            None
        }
    }

    /// Key points of the kinematic chain in world coordinates (z = 0 for planar robots):
    /// - planar / SCARA: base, each following joint, tip;
    /// - mobile: body centre, front centre;
    /// - CRS A465: base, shoulder, elbow, wrist centre, flange, tool tip.
    #[must_use]
    pub fn joint_positions(&self, q: &[f64]) -> Vec<V3> {
        match &self.model {
            Model::Arm(a) => self.arm_points(a, q).into_iter().map(V2::to_v3).collect(),
            Model::Mobile(m) => {
                let (c, h) = self.mobile_frame(m, q);
                vec![c.to_v3(), (c + V2::polar(h) * (m.length * 0.5)).to_v3()]
            }
            Model::Crs { spec, .. } => self.crs_points(spec, q).to_vec(),
        }
    }

    fn arm_points(&self, a: &ArmSpec, q: &[f64]) -> Vec<V2> {
        let mut p = V2::from_array(a.base);
        let mut angle = 0.0;
        let mut out = Vec::with_capacity(a.links.len() + 1);
        out.push(p);
        for (i, l) in a.links.iter().enumerate() {
            angle += self.q(q, i);
            p = p + V2::polar(angle) * l.length;
            out.push(p);
        }
        out
    }

    fn mobile_frame(&self, m: &MobileSpec, q: &[f64]) -> (V2, f64) {
        let heading = if m.rotates { self.q(q, 2) } else { m.heading_deg.to_radians() };
        (V2::new(self.q(q, 0), self.q(q, 1)), heading)
    }

    fn crs_points(&self, c: &CrsSpec, q: &[f64]) -> [V3; 6] {
        let th = self.crs_joint_angles(q).unwrap_or([0.0; 6]);
        let base = Iso3 { trans: V3::from_array(c.base), ..Iso3::IDENTITY };
        let h = std::f64::consts::FRAC_PI_2;
        let t1 = base.compose(&Iso3::dh(th[0], c.d1, 0.0, -h));
        let t2 = t1.compose(&Iso3::dh(th[1] - h, 0.0, c.a2, 0.0));
        let t3 = t2.compose(&Iso3::dh(th[2] + h, 0.0, 0.0, h));
        let t4 = t3.compose(&Iso3::dh(th[3], c.d4, 0.0, -h));
        let t5 = t4.compose(&Iso3::dh(th[4], 0.0, 0.0, h));
        let t6 = t5.compose(&Iso3::dh(th[5], c.d6, 0.0, 0.0));
        let tip = t6.trans + t6.z_axis() * c.tool_length;
        [base.trans, t1.trans, t2.trans, t4.trans, t6.trans, tip]
    }

    /// The rotation axes of shoulder, elbow and wrist pitch (DH z1, z2, z4), unit vectors.
    fn crs_axes(&self, c: &CrsSpec, q: &[f64]) -> [V3; 3] {
        let th = self.crs_joint_angles(q).unwrap_or([0.0; 6]);
        let base = Iso3 { trans: V3::from_array(c.base), ..Iso3::IDENTITY };
        let h = std::f64::consts::FRAC_PI_2;
        let t1 = base.compose(&Iso3::dh(th[0], c.d1, 0.0, -h));
        let t2 = t1.compose(&Iso3::dh(th[1] - h, 0.0, c.a2, 0.0));
        let t3 = t2.compose(&Iso3::dh(th[2] + h, 0.0, 0.0, h));
        let t4 = t3.compose(&Iso3::dh(th[3], c.d4, 0.0, -h));
        [t1.z_axis(), t2.z_axis(), t4.z_axis()]
    }

    /// The shoulder's rotation axis (DH z1) of a CRS configuration, a unit vector.
    fn crs_shoulder_axis(&self, c: &CrsSpec, q: &[f64]) -> V3 {
        let th = self.crs_joint_angles(q).unwrap_or([0.0; 6]);
        Iso3::dh(th[0], c.d1, 0.0, -std::f64::consts::FRAC_PI_2).z_axis()
    }

    /// The pose at configuration `q` (one value per moving joint).
    #[must_use]
    pub fn pose(&self, q: &[f64]) -> Pose {
        match &self.model {
            Model::Arm(a) => {
                let pts = self.arm_points(a, q);
                let mut bodies = Vec::with_capacity(2 * a.links.len() + 1);
                if let Some(d) = &a.base_disc {
                    let color = self.look.as_ref().map_or(d.color, |l| l.cover_color);
                    bodies.push(Body2 { shape: Shape2::Disc { c: pts[0], r: d.radius }, color, link: None });
                }
                let mut points = Vec::with_capacity(a.links.len() * self.points_per_link);
                for (i, l) in a.links.iter().enumerate() {
                    let (s, e) = (pts[i], pts[i + 1]);
                    bodies.push(Body2 {
                        shape: Shape2::Capsule { a: s, b: e, r: l.width * 0.5 },
                        color: self.look.as_ref().map_or(l.color, |lk| lk.link_color),
                        link: Some(i as u16),
                    });
                    points.extend(self.fractions().map(|f| (i as u16, s + (e - s) * f)));
                }
                // Joint covers: a disc on every joint, on top of the links.
                if let Some(lk) = self.look.as_ref().filter(|lk| lk.cover_scale > 0.0) {
                    for (i, l) in a.links.iter().enumerate() {
                        bodies.push(Body2 {
                            shape: Shape2::Disc { c: pts[i], r: lk.cover_scale * l.width * 0.5 },
                            color: lk.cover_color,
                            link: Some(i as u16),
                        });
                    }
                }
                Pose::Planar { bodies, points }
            }
            Model::Mobile(m) => {
                let (c, h) = self.mobile_frame(m, q);
                let to_world = |x: f64, y: f64| c + V2::new(x, y).rotate(h);
                let (hl, hw) = (m.length * 0.5, m.width * 0.5);
                let rect = |x0: f64, x1: f64| {
                    Shape2::Polygon(vec![to_world(x0, -hw), to_world(x1, -hw), to_world(x1, hw), to_world(x0, hw)])
                };
                let front = hl - m.marker_length;
                let (body_color, marker_color) =
                    self.look.as_ref().map_or((m.body_color, m.marker_color), |l| (l.link_color, l.cover_color));
                let bodies = vec![
                    Body2 { shape: rect(-hl, hl), color: body_color, link: Some(0) },
                    Body2 { shape: rect(front, hl), color: marker_color, link: Some(1) },
                ];
                let mut points = Vec::with_capacity(2 * self.points_per_link);
                // Body points along the centre line behind the marker, inset from the ends;
                // marker points across the marker band's centre line, inset from the sides.
                let inset = 0.15 * (hl + front);
                let (bx0, bx1) = (-hl + inset, front - inset);
                points.extend(self.fractions().map(|f| (0u16, to_world(bx0 + (bx1 - bx0) * f, 0.0))));
                let mx = (front + hl) * 0.5;
                points.extend(self.fractions().map(|f| (1u16, to_world(mx, -hw * 0.6 + 1.2 * hw * f))));
                Pose::Planar { bodies, points }
            }
            Model::Crs { spec, .. } => {
                let p = self.crs_points(spec, q);
                let segs = [(p[0], p[1]), (p[1], p[2]), (p[2], p[3]), (p[3], p[5])];
                let mut bodies = Vec::with_capacity(4);
                let mut points = Vec::with_capacity(4 * self.points_per_link);
                let look = self.look.as_ref();
                let markers = look.is_none_or(|l| l.markers);
                for (i, ((a, b), l)) in segs.iter().zip(&spec.links).enumerate() {
                    let color = look.map_or(l.color, |lk| lk.link_color);
                    bodies.push(Body3 { a: *a, b: *b, r: l.radius, color, link: Some(i as u16) });
                    points.extend(self.fractions().map(|f| (i as u16, *a + (*b - *a) * f)));
                    // The marker belongs to the upper arm: its body and its tracked points
                    // (along its axis) follow the arm's.
                    if let (1, Some(d), true) = (i, &spec.decal, markers) {
                        let side = self.crs_shoulder_axis(spec, q) * d.offset;
                        let (da, db) = (*a + (*b - *a) * d.along[0] + side, *a + (*b - *a) * d.along[1] + side);
                        bodies.push(Body3 { a: da, b: db, r: d.radius, color: d.color, link: Some(1) });
                        points.extend(self.fractions().map(|f| (1u16, da + (db - da) * f)));
                    }
                }
                // Joint covers: drums along the shoulder, elbow and wrist pitch axes,
                // belonging to the link after the joint.
                if let Some(lk) = look.filter(|lk| lk.cover_scale > 0.0) {
                    let axes = self.crs_axes(spec, q);
                    let radius = |i: usize| spec.links.get(i).map_or(0.0, |l| l.radius);
                    for (k, axis) in axes.iter().enumerate() {
                        let r = radius(k).max(radius(k + 1));
                        let (c, h) = (p[k + 1], *axis * (COVER_HALF_LENGTH * r));
                        bodies.push(Body3 {
                            a: c - h,
                            b: c + h,
                            r: lk.cover_scale * r,
                            color: lk.cover_color,
                            link: Some(k as u16 + 1),
                        });
                    }
                }
                Pose::Spatial { bodies, points }
            }
        }
    }

    /// True when a CRS configuration keeps every moving link above the floor (always
    /// true for other robots or when `keep_above_floor` is off).
    #[must_use]
    pub fn above_floor(&self, q: &[f64]) -> bool {
        let Model::Crs { spec, .. } = &self.model else {
            return true;
        };
        if !spec.keep_above_floor {
            return true;
        }
        let floor = spec.base[2];
        match self.pose(q) {
            Pose::Spatial { bodies, .. } => bodies.iter().skip(1).all(|b| b.a.z.min(b.b.z) - b.r >= floor),
            Pose::Planar { .. } => true,
        }
    }
}
