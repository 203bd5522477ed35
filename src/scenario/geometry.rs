//! Geometry of the simulated world: the one place that uses parry2d (contains point, segment and
//! disc intersection, shape distance) for obstacles and areas.
//!
//! Every query first rejects on the shape's bounding box (a few comparisons), so the cost of a miss is
//! tiny; the exact parry2d query runs only when the boxes overlap.

use crate::scenario::ir::Shape;
use glam::Vec2;
use parry2d::bounding_volume::{Aabb, BoundingVolume};
use parry2d::math::Pose;
use parry2d::query::PointQuery;
use parry2d::query::details::intersection_test_aabb_segment;
use parry2d::shape::{Ball, Polyline, Segment};

/// A shape prepared for fast queries (obstacle or area).
#[derive(Debug, Clone)]
pub struct Solid {
    /// The shape as declared (world coordinates).
    pub shape: Shape,
    aabb: Aabb,
    kind: SolidKind,
}

#[derive(Debug, Clone)]
struct PolygonData {
    points: Vec<Vec2>,
    boundary: Polyline,
}

#[derive(Debug, Clone)]
enum SolidKind {
    /// Ball centred at the origin, queried in local coordinates around `center`.
    Circle { center: Vec2, ball: Ball },
    /// Axis-aligned rectangle: the bounding box is the shape.
    Rect,
    /// Closed polygon (convex or not): vertices plus the closed boundary polyline (boxed: rare and large).
    Polygon(Box<PolygonData>),
}

/// A solid is written as its declared shape and prepared again when read.
impl serde::Serialize for Solid {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        serde::Serialize::serialize(&self.shape, s)
    }
}

impl<'de> serde::Deserialize<'de> for Solid {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Solid, D::Error> {
        <Shape as serde::Deserialize>::deserialize(d).map(|shape| Solid::new(&shape))
    }
}

/// The bounding box of segment `a`–`b`, as [`Solid::blocks_segment_within`] takes it.
#[inline]
pub fn segment_box(a: Vec2, b: Vec2) -> Aabb {
    Aabb::new(a.min(b), a.max(b))
}

/// The bounding box of the disc of radius `r` around `c`, as [`Solid::intersects_disc_within`] takes it.
#[inline]
pub fn disc_box(c: Vec2, r: f32) -> Aabb {
    Aabb::new(c - Vec2::splat(r), c + Vec2::splat(r))
}

impl Solid {
    /// Prepares `shape` for queries.
    pub fn new(shape: &Shape) -> Solid {
        match shape {
            Shape::Circle { center, radius } => Solid {
                shape: shape.clone(),
                aabb: Aabb::new(*center - Vec2::splat(*radius), *center + Vec2::splat(*radius)),
                kind: SolidKind::Circle { center: *center, ball: Ball::new(*radius) },
            },
            Shape::Rect { min, max } => Solid {
                shape: shape.clone(),
                aabb: Aabb::new(min.min(*max), max.max(*min)),
                kind: SolidKind::Rect,
            },
            Shape::Polygon { points } => {
                let n = points.len() as u32;
                let indices = (0..n).map(|i| [i, (i + 1) % n]).collect();
                let aabb = Aabb::from_points(points.iter().copied());
                Solid {
                    shape: shape.clone(),
                    aabb,
                    kind: SolidKind::Polygon(Box::new(PolygonData {
                        points: points.clone(),
                        boundary: Polyline::new(points.clone(), Some(indices)),
                    })),
                }
            }
        }
    }

    /// Whether `p` lies inside the shape (boundary included). The bounding-box test is inlined into
    /// the caller; the exact test is a call only when the box holds `p`.
    #[inline]
    pub fn contains(&self, p: Vec2) -> bool {
        self.aabb.contains_local_point(p) && (matches!(self.kind, SolidKind::Rect) || self.contains_in_box(p))
    }

    /// [`Solid::contains`] for a point inside the bounding box.
    #[inline(never)]
    fn contains_in_box(&self, p: Vec2) -> bool {
        match &self.kind {
            SolidKind::Circle { center, ball } => ball.contains_local_point(p - *center),
            SolidKind::Rect => true,
            SolidKind::Polygon(poly) => parry2d::utils::point_in_poly2d(p, &poly.points),
        }
    }

    /// Distance from `p` to the shape's boundary (≥ 0), whether `p` is inside or outside.
    fn boundary_distance(&self, p: Vec2) -> f32 {
        match &self.kind {
            SolidKind::Circle { center, ball } => ball.distance_to_local_point(p - *center, false).abs(),
            SolidKind::Rect => {
                let proj = self.aabb.project_local_point(p, false);
                (proj.point - p).length()
            }
            SolidKind::Polygon(poly) => {
                let proj = poly.boundary.project_local_point(p, false);
                (proj.point - p).length()
            }
        }
    }

    /// Signed depth of `p`: distance to the boundary, positive inside, negative outside.
    pub fn depth(&self, p: Vec2) -> f32 {
        let d = self.boundary_distance(p);
        if self.contains(p) { d } else { -d }
    }

    /// Whether the segment `a`–`b` touches the shape (line of sight blocked; Sect. 5.4).
    /// The bounding-box test is inlined into the caller; the exact test is a call only when the boxes
    /// overlap.
    #[inline]
    pub fn blocks_segment(&self, a: Vec2, b: Vec2) -> bool {
        self.blocks_segment_within(&segment_box(a, b), a, b)
    }

    /// Whether the shape's bounding box overlaps the box `b`; when it does not, no point of `b` lies in
    /// the shape.
    #[inline]
    pub fn box_overlaps(&self, b: &Aabb) -> bool {
        self.aabb.intersects(b)
    }

    /// [`Solid::blocks_segment`] given the segment's bounding box ([`segment_box`]), computed once for
    /// testing the segment against several shapes.
    #[inline]
    pub fn blocks_segment_within(&self, seg_box: &Aabb, a: Vec2, b: Vec2) -> bool {
        self.aabb.intersects(seg_box) && self.blocks_segment_in_box(a, b)
    }

    /// [`Solid::blocks_segment`] for a segment whose bounding box overlaps the shape's.
    #[inline(never)]
    fn blocks_segment_in_box(&self, a: Vec2, b: Vec2) -> bool {
        let segment = Segment::new(a, b);
        match &self.kind {
            SolidKind::Circle { center, ball } => {
                segment.distance_to_local_point(*center, true) <= ball.radius
            }
            SolidKind::Rect => intersection_test_aabb_segment(&self.aabb, &segment),
            SolidKind::Polygon(poly) => {
                // Inside, or crossing the boundary.
                self.contains(a)
                    || poly.boundary.segments().any(|edge| {
                        parry2d::utils::segments_intersection2d(edge.a, edge.b, a, b, 1e-6).is_some()
                    })
            }
        }
    }

    /// Whether the disc of radius `r` around `c` touches the shape (Eq. 7's scope test).
    /// (Inlined up to the bounding-box test, like [`Solid::blocks_segment`].)
    #[inline]
    pub fn intersects_disc(&self, c: Vec2, r: f32) -> bool {
        self.intersects_disc_within(&disc_box(c, r), c, r)
    }

    /// [`Solid::intersects_disc`] given the disc's bounding box ([`disc_box`]), computed once for
    /// testing the disc against several shapes.
    #[inline]
    pub fn intersects_disc_within(&self, disc_box: &Aabb, c: Vec2, r: f32) -> bool {
        if r <= 0.0 {
            return false;
        }
        self.aabb.intersects(disc_box) && self.disc_in_box(c, r)
    }

    /// [`Solid::intersects_disc`] for a disc whose bounding box overlaps the shape's.
    #[inline(never)]
    fn disc_in_box(&self, c: Vec2, r: f32) -> bool {
        self.point_distance(c) <= r
    }

    /// Separation between two shapes (0 when they touch or overlap): the smallest gap between them.
    /// Circle pairs and circle–shape pairs use point queries (no allocation); other pairs use parry2d's
    /// generic `distance`, treating polygons as their convex hull.
    pub fn gap(&self, other: &Solid) -> f32 {
        match (&self.kind, &other.kind) {
            (SolidKind::Circle { center, ball }, _) => (other.point_distance(*center) - ball.radius).max(0.0),
            (_, SolidKind::Circle { center, ball }) => (self.point_distance(*center) - ball.radius).max(0.0),
            (SolidKind::Rect, SolidKind::Rect) => {
                let d =
                    (self.aabb.mins - other.aabb.maxs).max(other.aabb.mins - self.aabb.maxs).max(Vec2::ZERO);
                d.length()
            }
            _ => {
                let (s1, p1) = self.parry_shape();
                let (s2, p2) = other.parry_shape();
                let (pos1, pos2) = (Pose::from_translation(p1), Pose::from_translation(p2));
                parry2d::query::distance(&pos1, s1.as_ref(), &pos2, s2.as_ref())
                    .map_or(0.0, |d| d.distance.max(0.0))
            }
        }
    }

    /// Whether two shapes overlap (touching counts).
    pub fn overlaps(&self, other: &Solid) -> bool {
        if !self.aabb.intersects(&other.aabb) {
            return false;
        }
        match (&self.kind, &other.kind) {
            (SolidKind::Circle { center, ball }, _) => other.point_distance(*center) <= ball.radius,
            (_, SolidKind::Circle { center, ball }) => self.point_distance(*center) <= ball.radius,
            (SolidKind::Rect, SolidKind::Rect) => true,
            _ => {
                let (s1, p1) = self.parry_shape();
                let (s2, p2) = other.parry_shape();
                let (pos1, pos2) = (Pose::from_translation(p1), Pose::from_translation(p2));
                parry2d::query::intersection_test(&pos1, s1.as_ref(), &pos2, s2.as_ref())
                    .map(|i| i.intersecting)
                    .unwrap_or(true)
            }
        }
    }

    /// Distance from `p` to the shape (0 inside).
    pub fn point_distance(&self, p: Vec2) -> f32 {
        if self.contains(p) { 0.0 } else { self.boundary_distance(p) }
    }

    /// The shape as a parry2d shape (local frame) and its translation; for the rare shape–shape queries.
    fn parry_shape(&self) -> (Box<dyn parry2d::shape::Shape>, Vec2) {
        match &self.kind {
            SolidKind::Circle { center, ball } => (Box::new(*ball), *center),
            SolidKind::Rect => {
                (Box::new(parry2d::shape::Cuboid::new(self.aabb.half_extents())), self.aabb.center())
            }
            SolidKind::Polygon(data) => match parry2d::shape::ConvexPolygon::from_convex_hull(&data.points) {
                Some(poly) => (Box::new(poly), Vec2::ZERO),
                None => (Box::new(parry2d::shape::Cuboid::new(self.aabb.half_extents())), self.aabb.center()),
            },
        }
    }

    /// The bounding box `(min, max)`.
    pub fn bounds(&self) -> (Vec2, Vec2) {
        (self.aabb.mins, self.aabb.maxs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(x: f32, y: f32, r: f32) -> Solid {
        Solid::new(&Shape::Circle { center: Vec2::new(x, y), radius: r })
    }

    #[test]
    fn circle_queries() {
        let c = circle(10.0, 10.0, 5.0);
        assert!(c.contains(Vec2::new(12.0, 10.0)));
        assert!(!c.contains(Vec2::new(16.0, 10.0)));
        assert!((c.depth(Vec2::new(12.0, 10.0)) - 3.0).abs() < 1e-5);
        assert!((c.depth(Vec2::new(20.0, 10.0)) + 5.0).abs() < 1e-5);
        assert!(c.blocks_segment(Vec2::new(0.0, 10.0), Vec2::new(20.0, 10.0)));
        assert!(!c.blocks_segment(Vec2::new(0.0, 16.0), Vec2::new(20.0, 16.0)));
        assert!(c.intersects_disc(Vec2::new(20.0, 10.0), 5.0));
        assert!(!c.intersects_disc(Vec2::new(20.0, 10.0), 4.9));
    }

    #[test]
    fn rect_and_polygon_queries() {
        let r = Solid::new(&Shape::Rect { min: Vec2::new(0.0, 0.0), max: Vec2::new(10.0, 4.0) });
        assert!(r.contains(Vec2::new(5.0, 2.0)));
        assert!((r.depth(Vec2::new(5.0, 1.0)) - 1.0).abs() < 1e-5);
        assert!((r.depth(Vec2::new(13.0, 2.0)) + 3.0).abs() < 1e-5);
        assert!(r.blocks_segment(Vec2::new(5.0, -5.0), Vec2::new(5.0, 10.0)));
        assert!(!r.blocks_segment(Vec2::new(11.0, -5.0), Vec2::new(11.0, 10.0)));
        // An L-shaped (non-convex) polygon: the notch is outside.
        let l = Solid::new(&Shape::Polygon {
            points: vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(10.0, 0.0),
                Vec2::new(10.0, 4.0),
                Vec2::new(4.0, 4.0),
                Vec2::new(4.0, 10.0),
                Vec2::new(0.0, 10.0),
            ],
        });
        assert!(l.contains(Vec2::new(2.0, 8.0)));
        assert!(!l.contains(Vec2::new(8.0, 8.0)));
        assert!(l.blocks_segment(Vec2::new(8.0, 8.0), Vec2::new(8.0, -2.0)));
        assert!(!l.blocks_segment(Vec2::new(6.0, 6.0), Vec2::new(9.0, 9.0)));
        assert!((l.gap(&circle(20.0, 2.0, 5.0)) - 5.0).abs() < 1e-4);
        assert!(l.overlaps(&circle(12.0, 2.0, 3.0)));
        let r2 = Solid::new(&Shape::Rect { min: Vec2::new(13.0, 8.0), max: Vec2::new(20.0, 9.0) });
        assert!((r.gap(&r2) - 5.0).abs() < 1e-5, "gap (3, 4) → 5");
        assert!(!r.overlaps(&r2));
        assert!(r.overlaps(&circle(12.0, 2.0, 2.0)));
        assert!(!r.overlaps(&circle(12.0, 2.0, 1.9)));
        assert!((r.gap(&circle(13.0, 8.0, 1.0)) - 4.0).abs() < 1e-5);
    }
}

/// Most vertices a polygon may have (validation is quadratic in them, queries linear).
pub const MAX_POLYGON_POINTS: usize = 1000;

/// What is wrong with `points` as a polygon, if anything: too few or too many vertices, a vertex that is
/// not finite, (near) zero area, or two edges that cross or touch other than at their shared vertex
/// (not a simple polygon). `None` for a valid polygon.
pub fn polygon_defect(points: &[Vec2]) -> Option<String> {
    let n = points.len();
    if n < 3 {
        return Some("a polygon needs at least 3 points".into());
    }
    if n > MAX_POLYGON_POINTS {
        return Some(format!("a polygon has at most {MAX_POLYGON_POINTS} points, this one {n}"));
    }
    if let Some(k) = points.iter().position(|p| !p.is_finite()) {
        return Some(format!("point {} is not finite", k + 1));
    }
    let (p0, far) = (
        points[0].as_dvec2(),
        points.iter().map(|p| p.as_dvec2()).max_by(|a, b| {
            a.distance_squared(points[0].as_dvec2()).total_cmp(&b.distance_squared(points[0].as_dvec2()))
        }),
    );
    let far = far.unwrap_or(p0);
    if points.iter().all(|p| (far - p0).perp_dot(p.as_dvec2() - p0) == 0.0) {
        return Some("the polygon has zero area (its points lie on one line)".into());
    }
    let edge = |i: usize| (points[i].as_dvec2(), points[(i + 1) % n].as_dvec2());
    for i in 0..n {
        for j in i + 1..n {
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            let ((a, b), (c, d)) = (edge(i), edge(j));
            let hit = if adjacent {
                // Adjacent edges share one vertex; they may not fold back onto each other.
                let shared = if j == i + 1 { b } else { a };
                let (u, v) = if j == i + 1 { (a - shared, d - shared) } else { (b - shared, c - shared) };
                u.perp_dot(v) == 0.0 && u.dot(v) > 0.0
            } else {
                segments_touch(a, b, c, d)
            };
            if hit {
                return Some(format!(
                    "edges {} and {} cross: the polygon is not simple (points in order around it, no crossing)",
                    i + 1,
                    j + 1
                ));
            }
        }
    }
    let twice_area: f64 = (0..n)
        .map(|i| {
            let (a, b) = (points[i].as_dvec2(), points[(i + 1) % n].as_dvec2());
            a.x * b.y - b.x * a.y
        })
        .sum();
    let (lo, hi) = points.iter().fold((points[0], points[0]), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let extent = f64::from((hi - lo).max_element());
    if twice_area.abs() <= 1e-9 * extent * extent || extent == 0.0 {
        return Some("the polygon has zero area".into());
    }
    None
}

/// Whether closed segments `ab` and `cd` share a point (orientation tests, exact on `f64`s of `f32`s).
fn segments_touch(a: glam::DVec2, b: glam::DVec2, c: glam::DVec2, d: glam::DVec2) -> bool {
    let orient = |p: glam::DVec2, q: glam::DVec2, r: glam::DVec2| (q - p).perp_dot(r - p);
    let on = |p: glam::DVec2, q: glam::DVec2, r: glam::DVec2| {
        r.x >= p.x.min(q.x) && r.x <= p.x.max(q.x) && r.y >= p.y.min(q.y) && r.y <= p.y.max(q.y)
    };
    let (d1, d2, d3, d4) = (orient(c, d, a), orient(c, d, b), orient(a, b, c), orient(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on(c, d, a))
        || (d2 == 0.0 && on(c, d, b))
        || (d3 == 0.0 && on(a, b, c))
        || (d4 == 0.0 && on(a, b, d))
}

#[cfg(test)]
mod polygon_tests {
    use super::*;

    #[test]
    fn polygon_defects() {
        let v = |p: &[(f32, f32)]| p.iter().map(|&(x, y)| Vec2::new(x, y)).collect::<Vec<_>>();
        assert_eq!(polygon_defect(&v(&[(0., 0.), (10., 0.), (10., 10.), (0., 10.)])), None);
        assert_eq!(
            polygon_defect(&v(&[(0., 0.), (10., 0.), (5., 5.), (10., 10.), (0., 10.)])),
            None,
            "concave is fine"
        );
        let bowtie = polygon_defect(&v(&[(0., 0.), (10., 10.), (10., 0.), (0., 10.)])).unwrap();
        assert!(bowtie.contains("not simple"), "{bowtie}");
        assert!(polygon_defect(&v(&[(0., 0.), (5., 5.), (10., 10.)])).unwrap().contains("zero area"));
        assert!(polygon_defect(&v(&[(0., 0.), (1., 0.), (f32::NAN, 1.)])).unwrap().contains("not finite"));
        assert!(polygon_defect(&v(&[(0., 0.), (1., 0.)])).unwrap().contains("at least 3"));
        // A spike that folds back along its own edge.
        let fold = polygon_defect(&v(&[(0., 0.), (10., 0.), (5., 0.), (5., 5.)])).unwrap();
        assert!(fold.contains("not simple"), "{fold}");
    }
}
