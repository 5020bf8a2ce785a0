//! Body plans: a skeleton (a tree of bones, each a rigid frame with a length, a radius profile and
//! joint limits) plus the shape primitives carried by each bone.
//!
//! This follows how SHREC'15 built its database (Lian et al. 2015, "SHREC'15 Track: Non-rigid 3D
//! Shape Retrieval", section 2): one source model per class, a skeleton built for it, and new poses
//! made by articulating around its joints. We have no source meshes, so a class's model *is* its
//! skeleton with a swept radius per bone (capsules and tapered cones) and a few rigid extras (heads,
//! rings of tools). The catalogue of classes lives in [`crate::catalogue`].

use crate::geom::{Rot, V3};
use serde::Serialize;

/// A shape primitive in a bone's local frame (the bone runs along local +z from the origin).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Prim {
    /// A tapered capsule ("round cone"): the segment `a`-`b` swept by a ball whose radius goes
    /// linearly from `ra` to `rb`.
    Cone {
        /// First end.
        a: V3,
        /// Second end.
        b: V3,
        /// Radius at `a`.
        ra: f64,
        /// Radius at `b`.
        rb: f64,
    },
    /// A torus (a ring: genus one) centred at `center` around the unit `axis`.
    Torus {
        /// Centre.
        center: V3,
        /// Unit axis of the ring.
        axis: V3,
        /// Ring radius (centre to tube axis).
        major: f64,
        /// Tube radius.
        minor: f64,
    },
}

/// Joint limits in radians: bend about the bone's local x, bend about local y, twist about local
/// z, each as `[min, max]`.
pub type Limits = [[f64; 2]; 3];

/// One bone: a rigid frame attached to its parent's frame at `anchor`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bone {
    /// A short name (for meta.json and debugging).
    pub name: String,
    /// The parent bone, `None` for the root.
    pub parent: Option<usize>,
    /// Where the joint sits, in the parent's frame (the root: in world coordinates).
    pub anchor: V3,
    /// Rest orientation relative to the parent's frame.
    pub rest: Rot,
    /// Length along local +z.
    pub length: f64,
    /// Radius at the joint (0: the bone has no swept body of its own).
    pub r0: f64,
    /// Radius at the tip.
    pub r1: f64,
    /// Joint limits (bend x, bend y, twist).
    pub limits: Limits,
    /// Extra rigid primitives in this bone's frame.
    pub extras: Vec<Prim>,
}

/// A pair of parts that touch in a topology-changed pose: the tip of bone `tip` is brought onto
/// bone `target` by moving the `chain` joints from `tip` upwards.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Contact {
    /// The bone whose tip moves.
    pub tip: usize,
    /// How many joints, from `tip` towards the root, may move.
    pub chain: usize,
    /// The bone it touches.
    pub target: usize,
}

/// One class's base model: skeleton, primitives, blending and expected topology.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BodyPlan {
    /// Class name (written to the .cla).
    pub name: String,
    /// The body-plan family (humanoid, quadruped, ...).
    pub family: String,
    /// Bones, parents before children.
    pub bones: Vec<Bone>,
    /// Blend radius of the smooth union.
    pub blend: f64,
    /// Genus of the base model (the number of rings).
    pub genus: usize,
    /// Part pairs that may be made to touch for topology-changed members.
    pub contacts: Vec<Contact>,
    /// Scale of random poses (1: the full joint limits).
    pub amplitude: f64,
}

/// No motion.
pub const FIXED: Limits = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]];

/// Symmetric limits: bend ±`bx` about x, ±`by` about y, twist ±`tw`.
pub fn sym(bx: f64, by: f64, tw: f64) -> Limits {
    [[-bx, bx], [-by, by], [-tw, tw]]
}

/// A hinge about local x within `[lo, hi]` (plus a little twist `tw`).
pub fn hinge(lo: f64, hi: f64, tw: f64) -> Limits {
    [[lo, hi], [-0.05, 0.05], [-tw, tw]]
}

impl BodyPlan {
    /// A new empty plan.
    pub fn new(name: &str, family: &str, blend: f64) -> Self {
        BodyPlan {
            name: name.to_string(),
            family: family.to_string(),
            bones: Vec::new(),
            blend,
            genus: 0,
            contacts: Vec::new(),
            amplitude: 1.0,
        }
    }

    /// The rest-pose world frame of bone `b` (origin, rotation).
    pub fn rest_frame(&self, b: usize) -> (V3, Rot) {
        let f = crate::pose::frames(self, &crate::pose::Pose::rest(self))[b];
        (f.origin, f.rot)
    }

    /// Adds a bone given in rest-pose world coordinates: the joint at `at`, pointing along
    /// `dir`, with its primary bend axis (local x) along `side`.
    #[allow(clippy::too_many_arguments)]
    pub fn add(
        &mut self,
        name: &str,
        parent: Option<usize>,
        at: V3,
        dir: V3,
        side: V3,
        length: f64,
        radii: (f64, f64),
        limits: Limits,
    ) -> usize {
        let world = Rot::frame(dir, side);
        let (anchor, rest) = match parent {
            None => (at, world),
            Some(p) => {
                let (o, r) = self.rest_frame(p);
                let rt = r.transpose();
                (rt.apply(crate::geom::sub(at, o)), rt.mul(&world))
            }
        };
        self.bones.push(Bone {
            name: name.to_string(),
            parent,
            anchor,
            rest,
            length,
            r0: radii.0,
            r1: radii.1,
            limits,
            extras: Vec::new(),
        });
        self.bones.len() - 1
    }

    /// Adds a chain in rest-pose world coordinates: segment `i` points along `dirs[i]` (the last
    /// entry repeats) from the previous tip. `radii` has one more entry than `lengths`; `limits`
    /// likewise repeats its last entry.
    #[allow(clippy::too_many_arguments)]
    pub fn limb(
        &mut self,
        name: &str,
        parent: usize,
        at: V3,
        dirs: &[V3],
        side: V3,
        lengths: &[f64],
        radii: &[f64],
        limits: &[Limits],
    ) -> Vec<usize> {
        let mut ids = Vec::new();
        let mut p = parent;
        let mut pos = at;
        for (i, &len) in lengths.iter().enumerate() {
            let d = crate::geom::normalize(dirs[i.min(dirs.len() - 1)]);
            let lim = limits[i.min(limits.len() - 1)];
            let id = self.add(
                &format!("{name}{i}"),
                Some(p),
                pos,
                d,
                side,
                len,
                (radii[i], radii[i + 1]),
                lim,
            );
            pos = crate::geom::add(pos, crate::geom::scale(d, len));
            ids.push(id);
            p = id;
        }
        ids
    }

    /// World point `w` (rest pose) in bone `b`'s frame.
    fn local_point(&self, b: usize, w: V3) -> V3 {
        let (o, r) = self.rest_frame(b);
        r.transpose().apply(crate::geom::sub(w, o))
    }

    /// Adds a ball at world (rest) position `center` to bone `b`.
    pub fn ball_w(&mut self, b: usize, center: V3, r: f64) {
        let c = self.local_point(b, center);
        self.ball(b, c, r);
    }

    /// Adds a tapered capsule between world (rest) points to bone `b`.
    pub fn cone_w(&mut self, b: usize, a: V3, e: V3, ra: f64, rb: f64) {
        let (la, le) = (self.local_point(b, a), self.local_point(b, e));
        self.cone(b, la, le, ra, rb);
    }

    /// Adds a ring at world (rest) position and axis to bone `b`.
    pub fn ring_w(&mut self, b: usize, center: V3, axis: V3, major: f64, minor: f64) {
        let c = self.local_point(b, center);
        let (_, r) = self.rest_frame(b);
        let a = r.transpose().apply(axis);
        self.ring(b, c, a, major, minor);
    }

    /// The rest-pose world tip of bone `b`.
    pub fn tip_w(&self, b: usize) -> V3 {
        crate::pose::joint_positions(self, &crate::pose::Pose::rest(self))[b].1
    }

    /// Adds a ball of radius `r` at `center` in bone `b`'s frame.
    pub fn ball(&mut self, b: usize, center: V3, r: f64) {
        self.bones[b].extras.push(Prim::Cone {
            a: center,
            b: center,
            ra: r,
            rb: r,
        });
    }

    /// Adds a tapered capsule in bone `b`'s frame.
    pub fn cone(&mut self, b: usize, a: V3, e: V3, ra: f64, rb: f64) {
        self.bones[b].extras.push(Prim::Cone { a, b: e, ra, rb });
    }

    /// Adds a ring in bone `b`'s frame and counts it in the genus.
    pub fn ring(&mut self, b: usize, center: V3, axis: V3, major: f64, minor: f64) {
        self.bones[b].extras.push(Prim::Torus {
            center,
            axis: crate::geom::normalize(axis),
            major,
            minor,
        });
        self.genus += 1;
    }

    /// Declares that the tip of `tip` may touch `target` (moving `chain` joints).
    pub fn contact(&mut self, tip: usize, chain: usize, target: usize) {
        self.contacts.push(Contact { tip, chain, target });
    }

    /// The smallest positive radius of any primitive (what the grid must resolve).
    pub fn min_radius(&self) -> f64 {
        let mut m = f64::INFINITY;
        for b in &self.bones {
            if b.r0 > 0.0 {
                m = m.min(b.r0.min(b.r1));
            }
            for p in &b.extras {
                m = m.min(match *p {
                    Prim::Cone { ra, rb, .. } => ra.min(rb),
                    Prim::Torus { minor, .. } => minor,
                });
            }
        }
        m
    }
}
