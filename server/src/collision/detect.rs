//! `ToolContact`: the tool against the collision surface, step by step —
//! broad phase (the swept tool's box against the refitted tree), exact
//! narrow phase (closest points of the tool's core and each candidate
//! triangle), one contact per local minimum of distance, and the sweep
//! rule that stops tunnelling.
//!
//! **One contact per local minimum.** A sphere on a flat patch is nearest
//! to one triangle's interior; its neighbours are nearest at shared edges
//! or corners. Counting every triangle within reach would make the contact
//! force grow with mesh density; so a triangle's report counts only when
//! its closest point is inside the face, and an edge's (a corner's) only
//! when *every* triangle sharing it reports that same edge (corner) — the
//! distance is then locally minimal there.
//!
//! **The sweep rule.** A triangle is touched only from the side the tool
//! came from: from its front when the tool's core was in front of it at
//! the previous pose, or while it stays in contact. A tool that crosses the
//! surface within one step (0.5 m/s at 1 kHz is 0.5 mm, a whole thin wall)
//! therefore keeps pushing the wall along the surface normal, with a depth
//! past its radius, instead of losing the contact or pushing the wall the
//! wrong way.

use super::closest::{segment_triangle, Feature, TrianglePoint};
use super::mapping::triangle_normal;
use super::patch::ContactPatch;
use super::surface::CollisionSurface;
use super::tool::{Pose, Tool, ToolShape};
use crate::physics::contact::{ContactPoint, ContactSet, PenaltyLaw};
use crate::{Mat3, Real, Vec3};
use nalgebra::UnitQuaternion;

/// Candidate triangles and reports one step keeps at most.
const MAX_REPORTS: usize = 4096;

/// What the haptic loop needs from one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolSample {
    pub in_contact: bool,
    /// Force on the tool (N).
    pub force: Vec3,
    /// Torque on the tool about its origin (N·m).
    pub torque: Vec3,
    /// Force-weighted mean contact point on the vessel (m).
    pub point: Vec3,
    /// Unit direction of the force (from the wall towards the tool).
    pub normal: Vec3,
    /// Deepest penetration at the end of the step (m).
    pub depth: Real,
    /// `∂F/∂x` of the tool (N/m), for `F ≈ F₀ + K (x − x₀)`.
    pub stiffness: Mat3,
    pub contacts: usize,
}

impl ToolSample {
    pub fn none() -> Self {
        ToolSample {
            in_contact: false,
            force: Vec3::zeros(),
            torque: Vec3::zeros(),
            point: Vec3::zeros(),
            normal: Vec3::zeros(),
            depth: 0.0,
            stiffness: Mat3::zeros(),
            contacts: 0,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Report {
    /// Feature key: face, edge (sorted vertex pair) or vertex.
    key: u64,
    tri: u32,
    core: Vec3,
    tp: TrianglePoint,
    normal: Vec3,
    depth: Real,
    /// Required reports for the feature to be a local minimum.
    degree: u32,
}

pub struct ToolContact {
    pub tool: Tool,
    pub surface: CollisionSurface,
    pub contacts: ContactSet,
    /// The tool's footprint each contact's force is spread over; `None`:
    /// onto the nearest triangle (a point contact).
    patch: Option<ContactPatch>,
    /// Per triangle: the side (+1 front, −1 back) it was touched from in
    /// the last step, 0 if untouched.
    side: Vec<i8>,
    touched: Vec<(u32, i8)>,
    touched_before: Vec<(u32, i8)>,
    candidates: Vec<u32>,
    reports: Vec<Report>,
    /// Candidates or reports left out for lack of room in the last step.
    pub overflow: bool,
    pub sample: ToolSample,
    /// The commanded pose the tool travels towards ([`Self::advance`]).
    target: Pose,
    /// The scene's bound on the tool's speed (m/s), when it gives one.
    max_speed: Option<Real>,
    /// What a rejected step must give back ([`Self::save`], [`Self::restore`]).
    saved: Saved,
    /// The surface at the start of the step, for the end-of-step pass.
    positions_start: Vec<Vec3>,
    side_from_start: bool,
}

/// The tool's state between steps, as it was before the step in progress.
#[derive(Debug, Clone)]
struct Saved {
    pose: Pose,
    previous: Pose,
    sample: ToolSample,
    touched_before: Vec<(u32, i8)>,
}

impl ToolContact {
    /// `patch_radius` > 0 spreads each contact over a disc of that
    /// radius ([`ContactPatch`]); 0 keeps it a point.
    pub fn new(tool: Tool, surface: CollisionSurface, law: PenaltyLaw, patch_radius: Real) -> Self {
        let t = surface.triangles.len();
        ToolContact {
            tool,
            contacts: ContactSet::new(law),
            patch: (patch_radius > 0.0).then(|| ContactPatch::new(&surface, patch_radius)),
            side: vec![0; t],
            touched: Vec::with_capacity(MAX_REPORTS),
            touched_before: Vec::with_capacity(MAX_REPORTS),
            // Twice the triangles: the end-of-step pass (`ran_into`) queries
            // the tree at both shapes before removing duplicates.
            candidates: Vec::with_capacity(2 * t.max(1)),
            reports: Vec::with_capacity(MAX_REPORTS),
            overflow: false,
            sample: ToolSample::none(),
            target: tool.pose,
            max_speed: None,
            saved: Saved {
                pose: tool.pose,
                previous: tool.previous,
                sample: ToolSample::none(),
                touched_before: Vec::with_capacity(MAX_REPORTS),
            },
            positions_start: vec![Vec3::zeros(); surface.positions.len()],
            side_from_start: false,
            surface,
        }
    }

    /// After the step's solve, with the wall at `x`: adds the contacts the
    /// wall ran into during the step — triangles on the tool's side at the
    /// start that now reach into it, which the start-of-step detection
    /// could not see (a wall following the retracting tool, or a stretched
    /// wall the tool just left springing back in one implicit step, through
    /// the tool). With `predict` (an implicit step) they are marked
    /// [`ContactPoint::predicted`](crate::physics::contact::ContactPoint::predicted).
    /// Returns whether it added any: the step must then be solved again
    /// with them. Allocates nothing.
    pub fn ran_into(&mut self, x: &[Vec3], h: Real, predict: bool) -> bool {
        if !self.tool.present {
            return false;
        }
        let before = self.contacts.len();
        // Candidates where the wall was at the start of the step and where
        // it is now: a wall that sprang back may have left the tool's box.
        let sweep = self.sweep_box();
        self.candidates.clear();
        let mut complete = self.surface.tree.query(&sweep, &mut self.candidates);
        self.positions_start
            .copy_from_slice(&self.surface.positions);
        self.surface.update(x);
        complete &= self.surface.tree.query(&sweep, &mut self.candidates);
        self.overflow |= !complete;
        self.candidates.sort_unstable();
        self.candidates.dedup();
        self.reports.clear();
        self.touched.clear();
        self.side_from_start = true;
        self.narrow(x, h);
        self.side_from_start = false;
        // Keep only new contacts: a feature already in the set is
        // linearised from the start of the step already. Every depth
        // counts, not only a spring-back through the tool: a wall that
        // follows a retracting tool reaches it a few µm within a step, and
        // left to the next step's detection that penetration throws it off
        // again (a limit cycle of touch, push-off and free step that made
        // the force jump 0 ↔ 48 mN at dt = 2 ms, and now and then at 1 ms).
        let mut k = before;
        while k < self.contacts.len() {
            let c = self.contacts.contacts()[k];
            let known = self.contacts.contacts()[..before]
                .iter()
                .any(|o| o.key == c.key);
            if known || c.depth <= 0.0 {
                self.contacts.swap_remove(k);
            } else {
                self.contacts.mark_predicted(k, predict);
                k += 1;
            }
        }
        let added = self.contacts.len() > before;
        if added {
            for &(t, sigma) in &self.touched {
                if self.side[t as usize] == 0
                    && self.touched_before.len() < self.touched_before.capacity()
                {
                    self.side[t as usize] = sigma;
                    self.touched_before.push((t, sigma));
                }
            }
            self.contacts.sort_by_depth();
        }
        self.touched.clear();
        // The surface stays at the end-of-step shape (where a servo_cf
        // lands until the next detection), its tree refitted to it.
        added
    }

    /// Bounds how fast the tool follows its commanded pose (m/s; `None`:
    /// only the wall slows it).
    pub fn set_max_speed(&mut self, max_speed: Option<Real>) {
        self.max_speed = max_speed;
    }

    /// Commands the tool's pose: the tool travels there over the coming
    /// steps ([`Self::advance`]). The first pose places it at once.
    pub fn set_pose(&mut self, pose: Pose) {
        if !self.tool.present {
            // First pose: no sweep from wherever the tool was parked.
            self.tool.previous = pose;
            self.tool.pose = pose;
        }
        self.target = pose;
        self.tool.present = true;
    }

    /// Puts the tool at `pose` with no sweep from where it was, keeping
    /// the contact history: for a quasi-static solve, where the way there
    /// does not matter (the error estimate's fine model).
    pub fn place(&mut self, pose: Pose) {
        self.tool.previous = pose;
        self.tool.pose = pose;
        self.target = pose;
        self.tool.present = true;
    }

    /// Moves the tool from its last pose towards the commanded one by at
    /// most half its radius (and, turning, by an angle that moves no core
    /// point further): the pose of the coming step.
    ///
    /// Where nothing of the surface is near the way, it goes there at once.
    ///
    /// Why: a tool that moves a whole radius in one step can go from out
    /// of reach of a surface to behind it, and one already touching it
    /// puts its core past the surface — through a tented wall, measured
    /// (`a_fast_small_tool_does_not_tunnel_through_a_thin_wall`). Half a
    /// radius keeps the core in front of any surface it touches less than
    /// half a radius deep, for any pose jump: a jump across the workspace
    /// slides the tool there (at 0.5 m/s for a 1 mm tip at 1 kHz) instead
    /// of teleporting it through the wall and leaving a force behind. The
    /// haptic sample's `x₀` is this pose.
    ///
    /// With the scene's `max_speed`, it moves at most that speed times the
    /// step `dt` in every step, near the wall or not: the pose a master
    /// jumps to is followed, not teleported to.
    pub fn advance(&mut self, dt: Real) {
        if !self.tool.present {
            return;
        }
        let from = self.tool.previous;
        // Nothing within reach of the whole way (one step old, with a
        // tool's width of margin): no contact to miss, so no need to crawl
        // for the wall's sake.
        let clear = self.path_is_clear(&from);
        let bound = self.max_speed.map(|v| v * dt);
        let reach = match (clear, bound) {
            // A tool parked far away comes back at once.
            (true, None) => {
                self.tool.pose = self.target;
                return;
            }
            (true, Some(b)) => b,
            (false, b) => b.map_or(0.5 * self.tool.radius, |b| b.min(0.5 * self.tool.radius)),
        };
        let d = self.target.position - from.position;
        let dist = d.norm();
        let position = if dist > reach {
            from.position + d * (reach / dist)
        } else {
            self.target.position
        };
        let orientation = if clear {
            self.target.orientation
        } else {
            self.turn_within(&from, reach)
        };
        self.tool.pose = Pose {
            position,
            orientation,
        };
    }

    /// The orientation towards the commanded one that moves no core point
    /// further than `reach`.
    fn turn_within(&self, from: &Pose, reach: Real) -> UnitQuaternion<Real> {
        let length = match self.tool.shape {
            ToolShape::Sphere => 0.0,
            ToolShape::Capsule { length } => length,
        };
        let max_angle = reach / (length + reach);
        let turn = from.orientation.rotation_to(&self.target.orientation);
        if turn.angle() > max_angle {
            turn.powf(max_angle / turn.angle()) * from.orientation
        } else {
            self.target.orientation
        }
    }

    /// Whether no triangle (as of the last step) comes within a tool's
    /// width of the tool swept from `from` to the target pose.
    fn path_is_clear(&mut self, from: &Pose) -> bool {
        let (a0, b0) = self.tool.core(from);
        let (a1, b1) = self.tool.core(&self.target);
        let margin = 2.0 * (self.tool.radius + self.surface.offset);
        let sweep = super::bvh::Aabb::of_points([a0, b0, a1, b1]).inflate(margin);
        self.candidates.clear();
        let complete = self.surface.tree.query(&sweep, &mut self.candidates);
        let clear = complete && self.candidates.is_empty();
        self.candidates.clear();
        clear
    }

    /// Keeps the state a step changes (the pose, the sweep's start, the
    /// side memory, the sample) so that [`Self::restore`] can undo the
    /// step. Allocates nothing.
    pub fn save(&mut self) {
        self.saved.pose = self.tool.pose;
        self.saved.previous = self.tool.previous;
        self.saved.sample = self.sample;
        self.saved.touched_before.clear();
        self.saved
            .touched_before
            .extend_from_slice(&self.touched_before);
    }

    /// Undoes everything the step since [`Self::save`] changed.
    pub fn restore(&mut self) {
        for &(t, _) in &self.touched_before {
            self.side[t as usize] = 0;
        }
        for &(t, sigma) in &self.saved.touched_before {
            self.side[t as usize] = sigma;
        }
        self.touched_before.clear();
        self.touched_before
            .extend_from_slice(&self.saved.touched_before);
        self.tool.pose = self.saved.pose;
        self.tool.previous = self.saved.previous;
        self.sample = self.saved.sample;
        self.contacts.clear();
    }

    /// Makes the step's tool pose the start of the next step's sweep.
    pub fn commit(&mut self) {
        self.tool.previous = self.tool.pose;
    }

    /// The surface point nearest to `p` at the last detected shape, as a
    /// spread over the mechanical nodes (where a `servo_cf` lands).
    pub fn nearest_surface_point(&mut self, p: Vec3) -> Option<ContactPoint> {
        self.surface.nearest(p, &mut self.candidates)
    }

    /// Takes the tool out of the scene: no contact from the next step, the
    /// contact history forgotten; the next pose places it anew (what
    /// happens when the master that held it is gone).
    pub fn release(&mut self) {
        self.reset();
        self.tool.present = false;
    }

    /// The patch radius (m), 0 for point contacts.
    pub fn patch_radius(&self) -> Real {
        self.patch.as_ref().map_or(0.0, |p| p.radius)
    }

    /// The most mechanical nodes one contact's patch spreads onto on the
    /// rest surface (0 for point contacts).
    pub fn widest_patch(&mut self) -> usize {
        match &mut self.patch {
            Some(p) => p.widest(&self.surface),
            None => 0,
        }
    }

    /// Forgets the contact history (after a reset).
    pub fn reset(&mut self) {
        for &(t, _) in &self.touched_before {
            self.side[t as usize] = 0;
        }
        self.touched_before.clear();
        self.contacts.clear();
        self.tool.pose = self.target;
        self.tool.previous = self.target;
        self.sample = ToolSample::none();
    }

    /// Finds the contacts of the coming step, tool at its commanded pose
    /// and the wall at `x`, and writes them (deepest first) into
    /// `self.contacts`. Allocates nothing.
    pub fn detect(&mut self, x: &[Vec3], h: Real) {
        self.contacts.clear();
        self.candidates.clear();
        self.reports.clear();
        self.touched.clear();
        self.overflow = false;
        if self.tool.present {
            self.surface.update(x);
            self.find(x, h);
        }
        // The side memory: this step's touched triangles replace the last.
        for &(t, _) in &self.touched_before {
            self.side[t as usize] = 0;
        }
        for &(t, sigma) in &self.touched {
            self.side[t as usize] = sigma;
        }
        std::mem::swap(&mut self.touched, &mut self.touched_before);
        self.contacts.sort_by_depth();
    }

    /// The box the tool sweeps this step, grown by its reach.
    fn sweep_box(&self) -> super::bvh::Aabb {
        let tool = self.tool;
        let (a1, b1) = tool.core(&tool.pose);
        let (a0, b0) = tool.core(&tool.previous);
        super::bvh::Aabb::of_points([a0, b0, a1, b1]).inflate(tool.radius + self.surface.offset)
    }

    fn find(&mut self, x: &[Vec3], h: Real) {
        let sweep = self.sweep_box();
        self.overflow |= !self.surface.tree.query(&sweep, &mut self.candidates);
        self.narrow(x, h);
    }

    /// The narrow phase over `self.candidates`, the wall at `x`.
    fn narrow(&mut self, x: &[Vec3], h: Real) {
        let tool = self.tool;
        let (a1, b1) = tool.core(&tool.pose);
        let (a0, b0) = tool.core(&tool.previous);
        for &t in &self.candidates {
            let r = tool.radius + self.surface.offsets.at(t as usize);
            let tri = self.surface.triangles[t as usize];
            let c = tri.map(|v| self.surface.positions[v]);
            let n = triangle_normal(c);
            if n == Vec3::zeros() {
                continue;
            }
            let (p, tp) = segment_triangle(a1, b1, c[0], c[1], c[2]);
            let offset = p - tp.point;
            let dist = offset.norm();
            if dist >= r {
                // Out of reach, unless the core has crossed the face's
                // plane close enough to the face (the in-plane offset of
                // the crossing under r): decided below.
                let plane = (p - c[0]).dot(&n);
                if dist * dist - plane * plane >= r * r {
                    continue;
                }
            }
            // The side the tool is on: remembered while in contact, else
            // where its core was at the previous pose.
            let remembered = self.side[t as usize];
            let sigma: Real = if remembered != 0 {
                remembered as Real
            } else {
                // The side the core was on at the previous pose — against
                // the triangle where it was then, when the wall has moved
                // since (the end-of-step pass of `ran_into`).
                let c0 = if self.side_from_start {
                    tri.map(|v| self.positions_start[v])
                } else {
                    c
                };
                let n0 = triangle_normal(c0);
                let (p0, tp0) = segment_triangle(a0, b0, c0[0], c0[1], c0[2]);
                let s0 = (p0 - tp0.point).dot(&n0);
                if self.surface.one_sided {
                    if s0 < 0.0 {
                        continue;
                    }
                    1.0
                } else if s0 >= 0.0 {
                    1.0
                } else {
                    -1.0
                }
            };
            let s = sigma * offset.dot(&n);
            let mut behind = false;
            let (normal, depth) = if s >= 0.0 {
                if dist >= r {
                    continue;
                }
                let nrm = if dist > 1e-12 * r {
                    offset / dist
                } else {
                    n * sigma
                };
                (nrm, r - dist)
            } else {
                // The core crossed the plane from the side it came from:
                // push back along that side's normal, by the distance to
                // the plane, while the crossing lies within reach of the
                // face (its in-plane offset from the face under r).
                let plane = sigma * (p - c[0]).dot(&n);
                if plane >= 0.0 || dist * dist - plane * plane >= r * r {
                    continue;
                }
                behind = true;
                (n * sigma, r - plane)
            };
            if self.touched.len() < self.touched.capacity() {
                self.touched.push((t, sigma as i8));
            } else {
                self.overflow = true;
            }
            let (key, degree) = match tp.feature {
                // Behind the surface every face near the crossing resists
                // on its own: no local-minimum test there.
                _ if behind => (t as u64, 1),
                Feature::Face => (t as u64, 1),
                Feature::Edge(k) => {
                    let (u, v) = (tri[k as usize], tri[(k as usize + 1) % 3]);
                    let (u, v) = (u.min(v) as u64, u.max(v) as u64);
                    (
                        (1u64 << 62) | (u << 31) | v,
                        self.surface.edge_degree[t as usize][k as usize] as u32,
                    )
                }
                Feature::Vertex(k) => {
                    let v = tri[k as usize];
                    ((2u64 << 62) | v as u64, self.surface.vertex_degree[v])
                }
            };
            if self.reports.len() == self.reports.capacity() {
                self.overflow = true;
                continue;
            }
            self.reports.push(Report {
                key,
                tri: t,
                core: p,
                tp,
                normal,
                depth,
                degree,
            });
        }
        // One contact per local minimum.
        self.reports.sort_unstable_by_key(|r| (r.key, r.tri));
        let mut i = 0;
        while i < self.reports.len() {
            let mut j = i + 1;
            while j < self.reports.len() && self.reports[j].key == self.reports[i].key {
                j += 1;
            }
            let rep = self.reports[i];
            if (j - i) as u32 >= rep.degree {
                let mut c = ContactPoint::empty();
                let ok = match &mut self.patch {
                    Some(patch) => patch.spread(&self.surface, rep.tri, &rep.tp, &mut c),
                    None => self
                        .surface
                        .spread_point(rep.tri as usize, rep.tp.bary, 1.0, &mut c)
                        .is_some(),
                };
                if ok {
                    // The spread point at `x` (not the triangle point: a
                    // mapped surface's point differs by its normal offset),
                    // so that depth changes are linear in node motion.
                    c.point = c.gather(x);
                    c.normal = rep.normal;
                    c.key = rep.key;
                    c.depth = rep.depth;
                    c.tool_point = rep.core;
                    c.tool_velocity = tool.velocity_at(rep.core, h);
                    self.contacts.push(c);
                } else {
                    self.overflow = true;
                }
            }
            i = j;
        }
    }
}
