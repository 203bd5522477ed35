//! Label placement for pictures: a small deterministic placer that puts each label at the first of a
//! few candidate positions around its anchor whose box stays inside the bounds and overlaps neither a
//! label placed before it nor a blocked region (markers, other text, a legend).
//!
//! Candidates come in rings of growing distance from the anchor, eight to a ring (right above first,
//! as labels read best there); when every candidate collides, the one overlapping least wins, so a
//! label is always placed.

/// A pixel box: `x0 <= x < x1`, `y0 <= y < y1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Rect {
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl Rect {
    /// The box of `size` with its top-left corner at `at`.
    pub fn at(at: (i32, i32), size: (u32, u32)) -> Self {
        Rect { x0: at.0, y0: at.1, x1: at.0 + size.0 as i32, y1: at.1 + size.1 as i32 }
    }

    /// The square of half-width `r` around `c`.
    pub fn around(c: (i32, i32), r: i32) -> Self {
        Rect { x0: c.0 - r, y0: c.1 - r, x1: c.0 + r, y1: c.1 + r }
    }

    /// Pixels the two boxes share.
    pub fn overlap(&self, o: &Rect) -> i64 {
        let w = (self.x1.min(o.x1) - self.x0.max(o.x0)).max(0);
        let h = (self.y1.min(o.y1) - self.y0.max(o.y0)).max(0);
        i64::from(w) * i64::from(h)
    }

    fn inside(&self, bounds: &Rect) -> bool {
        self.x0 >= bounds.x0 && self.y0 >= bounds.y0 && self.x1 <= bounds.x1 && self.y1 <= bounds.y1
    }

    /// The box moved by the least amount that puts it inside `bounds` (as far as it fits).
    fn clamped(self, bounds: &Rect) -> Rect {
        let shift = |lo: i32, hi: i32, min: i32, max: i32| {
            if lo < min {
                min - lo
            } else if hi > max {
                (max - hi).max(min - lo)
            } else {
                0
            }
        };
        let dx = shift(self.x0, self.x1, bounds.x0, bounds.x1);
        let dy = shift(self.y0, self.y1, bounds.y0, bounds.y1);
        Rect { x0: self.x0 + dx, y0: self.y0 + dy, x1: self.x1 + dx, y1: self.y1 + dy }
    }
}

/// Rings of candidates tried before settling for the least overlap.
const RINGS: i32 = 4;
/// Extra distance from the anchor per ring, in pixels.
const RING_STEP: i32 = 8;

/// Labels placed so far and the regions they avoid.
#[derive(Debug, Clone)]
pub(crate) struct Placer {
    bounds: Rect,
    blocked: Vec<Rect>,
    placed: Vec<Rect>,
}

impl Placer {
    /// A placer keeping labels inside `bounds`.
    pub fn new(bounds: Rect) -> Self {
        Placer { bounds, blocked: Vec::new(), placed: Vec::new() }
    }

    /// A region no label may cover (a marker, a legend, text drawn elsewhere).
    pub fn block(&mut self, r: Rect) {
        self.blocked.push(r);
    }

    /// The boxes of the labels placed so far, in placement order.
    #[cfg(test)]
    pub fn placed(&self) -> &[Rect] {
        &self.placed
    }

    /// Places a label of `size` near `anchor`, at least `gap` pixels from it, and returns its top-left
    /// corner.
    pub fn place(&mut self, anchor: (i32, i32), size: (u32, u32), gap: i32) -> (i32, i32) {
        let (w, h) = (size.0 as i32, size.1 as i32);
        let (x, y) = anchor;
        let mut best: Option<(i64, Rect)> = None;
        for ring in 0..RINGS {
            let d = gap + ring * RING_STEP;
            let corners = [
                (x + d, y - d - h + d / 2),
                (x + d, y + d - d / 2),
                (x - d - w, y - d - h + d / 2),
                (x - d - w, y + d - d / 2),
                (x - w / 2, y - d - h),
                (x - w / 2, y + d),
                (x + d, y - h / 2),
                (x - d - w, y - h / 2),
            ];
            for at in corners {
                let r = Rect::at(at, size).clamped(&self.bounds);
                let cost: i64 = self.blocked.iter().chain(&self.placed).map(|o| o.overlap(&r)).sum();
                let cost = if r.inside(&self.bounds) { cost } else { cost + i64::from(w * h) };
                if cost == 0 {
                    self.placed.push(r);
                    return (r.x0, r.y0);
                }
                if best.is_none_or(|(c, _)| cost < c) {
                    best = Some((cost, r));
                }
            }
        }
        let r = best.map_or(Rect::at(anchor, size), |(_, r)| r);
        self.placed.push(r);
        (r.x0, r.y0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn no_two_overlap(boxes: &[Rect]) {
        for (i, a) in boxes.iter().enumerate() {
            for b in &boxes[i + 1..] {
                assert_eq!(a.overlap(b), 0, "{a:?} overlaps {b:?}");
            }
        }
    }

    #[test]
    fn crowded_labels_do_not_overlap() {
        let bounds = Rect { x0: 0, y0: 0, x1: 400, y1: 300 };
        let mut placer = Placer::new(bounds);
        // Eight robots within 12 px of each other, each labelled `predator#k` (about 60 × 13 px).
        let anchors: Vec<(i32, i32)> = (0..8).map(|k| (200 + 4 * (k % 3), 150 + 4 * (k / 3))).collect();
        for &a in &anchors {
            placer.block(Rect::around(a, 6));
        }
        for &a in &anchors {
            placer.place(a, (60, 13), 7);
        }
        no_two_overlap(placer.placed());
        for r in placer.placed() {
            assert!(r.inside(&bounds));
            for &a in &anchors {
                assert_eq!(r.overlap(&Rect::around(a, 6)), 0, "{r:?} covers the robot at {a:?}");
            }
        }
    }

    #[test]
    fn labels_stay_inside_and_clear_of_blocked_regions() {
        let bounds = Rect { x0: 0, y0: 0, x1: 100, y1: 100 };
        let mut placer = Placer::new(bounds);
        let legend = Rect { x0: 60, y0: 0, x1: 100, y1: 40 };
        placer.block(legend);
        // An anchor in the top-right corner: right-above would leave the bounds and cover the legend.
        let at = placer.place((95, 45), (30, 10), 5);
        let r = Rect::at(at, (30, 10));
        assert!(r.inside(&bounds), "{r:?}");
        assert_eq!(r.overlap(&legend), 0, "{r:?}");
        // Deterministic: the same input gives the same place.
        let mut again = Placer::new(bounds);
        again.block(legend);
        assert_eq!(again.place((95, 45), (30, 10), 5), at);
    }
}
