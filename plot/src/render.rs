//! One frame of a flight, drawn in software (Gymnasium's `render()` in the Python package, the
//! animations of `animation`): a camera that follows the
//! vehicle from behind and above, a checkered floor (0.5 m squares) fading into the sky, the
//! fence's ring when there is one, the path flown so far, the goal (a green ball on a post), the
//! vehicle (its four arms, front ones red, and rotor discs, tilted as it flies; drawn at
//! [`VEHICLE_SCALE`] times its size so its attitude reads at a distance) with its shadow, and the
//! wind as a blue arrow. No GPU, no display, no dependency: a frame is a few milliseconds.

use nalgebra::{UnitQuaternion, Vector3};

/// How much larger than life the vehicle is drawn (its 9 cm span would be a few pixels).
pub const VEHICLE_SCALE: f64 = 2.5;
/// The CF2X's arm length [m] (centre to rotor).
const ARM_M: f64 = 0.0397;
const ROTOR_M: f64 = 0.023;
/// The camera: at least this far from what it looks at [m], this high above its horizon [rad],
/// this field of view (horizontal) [rad].
const CAMERA_M: f64 = 1.8;
const ELEVATION: f64 = 0.42;
const FOV: f64 = 1.05;
/// Wind arrow length per newton [m/N], and its longest.
const WIND_M_PER_N: f64 = 4.0;
const WIND_MAX_M: f64 = 0.8;

/// What a frame shows.
pub struct Scene<'a> {
    pub pos: Vector3<f64>,
    pub att: UnitQuaternion<f64>,
    pub goal: Vector3<f64>,
    /// The path flown so far, oldest first.
    pub trail: &'a [Vector3<f64>],
    /// The wind force acting [N, world frame].
    pub wind: Vector3<f64>,
    /// The fence: radius and ceiling [m].
    pub fence: Option<(f64, f64)>,
}

type Rgb = [f32; 3];

struct Camera {
    eye: Vector3<f64>,
    f: Vector3<f64>,
    r: Vector3<f64>,
    u: Vector3<f64>,
    focal: f64,
    cx: f64,
    cy: f64,
}

impl Camera {
    /// Behind and above the vehicle, aimed between it and the goal and backed off until both
    /// are in view.
    fn following(pos: Vector3<f64>, goal: Vector3<f64>, w: usize, h: usize) -> Camera {
        let target = (pos + goal) / 2.0;
        let span = (goal - pos).norm();
        let dist = CAMERA_M.max(0.6 + 0.75 * span / (FOV / 2.0).tan());
        let back = Vector3::new(0.0, -ELEVATION.cos(), ELEVATION.sin()) * dist;
        let mut eye = target + back;
        eye.z = eye.z.max(0.15);
        let f = (target - eye).normalize();
        let r = f.cross(&Vector3::z()).normalize();
        let u = r.cross(&f);
        Camera {
            eye,
            f,
            r,
            u,
            focal: (w as f64 / 2.0) / (FOV / 2.0).tan(),
            cx: w as f64 / 2.0,
            cy: h as f64 / 2.0,
        }
    }

    /// Pixel coordinates and depth of a world point, `None` behind the camera.
    fn project(&self, p: &Vector3<f64>) -> Option<(f64, f64, f64)> {
        let v = p - self.eye;
        let z = v.dot(&self.f);
        (z > 0.05).then(|| {
            (
                self.cx + self.focal * v.dot(&self.r) / z,
                self.cy - self.focal * v.dot(&self.u) / z,
                z,
            )
        })
    }

    fn ray(&self, x: f64, y: f64) -> Vector3<f64> {
        self.f + self.r * ((x - self.cx) / self.focal) - self.u * ((y - self.cy) / self.focal)
    }
}

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<Rgb>,
}

impl Canvas {
    fn blend(&mut self, x: i64, y: i64, c: Rgb, a: f32) {
        if a <= 0.0 || x < 0 || y < 0 || x >= self.w as i64 || y >= self.h as i64 {
            return;
        }
        let p = &mut self.px[y as usize * self.w + x as usize];
        for i in 0..3 {
            p[i] += (c[i] - p[i]) * a.min(1.0);
        }
    }

    /// A line `r` pixels wide in half, with a soft edge (antialiased).
    fn line(&mut self, a: (f64, f64), b: (f64, f64), r: f64, c: Rgb, alpha: f32) {
        let (x0, x1) = (a.0.min(b.0) - r - 1.0, a.0.max(b.0) + r + 1.0);
        let (y0, y1) = (a.1.min(b.1) - r - 1.0, a.1.max(b.1) + r + 1.0);
        if x1 < 0.0 || y1 < 0.0 || x0 > self.w as f64 || y0 > self.h as f64 {
            return;
        }
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len2 = (dx * dx + dy * dy).max(1e-12);
        for y in (y0.max(0.0) as i64)..=(y1.min(self.h as f64 - 1.0) as i64) {
            for x in (x0.max(0.0) as i64)..=(x1.min(self.w as f64 - 1.0) as i64) {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let t = (((px - a.0) * dx + (py - a.1) * dy) / len2).clamp(0.0, 1.0);
                let d = ((px - a.0 - t * dx).powi(2) + (py - a.1 - t * dy).powi(2)).sqrt();
                self.blend(x, y, c, alpha * (r + 0.5 - d).clamp(0.0, 1.0) as f32);
            }
        }
    }

    fn disc(&mut self, c0: (f64, f64), r: f64, c: Rgb, alpha: f32) {
        for y in
            ((c0.1 - r - 1.0).max(0.0) as i64)..=((c0.1 + r + 1.0).min(self.h as f64 - 1.0) as i64)
        {
            for x in ((c0.0 - r - 1.0).max(0.0) as i64)
                ..=((c0.0 + r + 1.0).min(self.w as f64 - 1.0) as i64)
            {
                let d = ((x as f64 + 0.5 - c0.0).powi(2) + (y as f64 + 0.5 - c0.1).powi(2)).sqrt();
                self.blend(x, y, c, alpha * (r + 0.5 - d).clamp(0.0, 1.0) as f32);
            }
        }
    }

    /// A convex polygon, filled.
    fn polygon(&mut self, pts: &[(f64, f64)], c: Rgb, alpha: f32) {
        if pts.len() < 3 {
            return;
        }
        let area: f64 = (0..pts.len())
            .map(|i| {
                let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
                a.0 * b.1 - b.0 * a.1
            })
            .sum();
        let s = area.signum();
        let x0 = pts
            .iter()
            .map(|p| p.0)
            .fold(f64::INFINITY, f64::min)
            .max(0.0);
        let x1 = pts
            .iter()
            .map(|p| p.0)
            .fold(f64::NEG_INFINITY, f64::max)
            .min(self.w as f64 - 1.0);
        let y0 = pts
            .iter()
            .map(|p| p.1)
            .fold(f64::INFINITY, f64::min)
            .max(0.0);
        let y1 = pts
            .iter()
            .map(|p| p.1)
            .fold(f64::NEG_INFINITY, f64::max)
            .min(self.h as f64 - 1.0);
        if x0 > x1 || y0 > y1 {
            return;
        }
        for y in (y0 as i64)..=(y1 as i64) {
            for x in (x0 as i64)..=(x1 as i64) {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let inside = (0..pts.len()).all(|i| {
                    let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
                    s * ((b.0 - a.0) * (py - a.1) - (b.1 - a.1) * (px - a.0)) >= 0.0
                });
                if inside {
                    self.blend(x, y, c, alpha);
                }
            }
        }
    }

    fn bytes(&self) -> Vec<u8> {
        self.px
            .iter()
            .flat_map(|p| p.map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8))
            .collect()
    }
}

const SKY_TOP: Rgb = [0.42, 0.62, 0.86];
const SKY_LOW: Rgb = [0.86, 0.91, 0.96];
const FLOOR_A: Rgb = [0.55, 0.60, 0.52];
const FLOOR_B: Rgb = [0.47, 0.52, 0.45];

fn mix(a: Rgb, b: Rgb, t: f32) -> Rgb {
    [0, 1, 2].map(|i| a[i] + (b[i] - a[i]) * t)
}

fn background(cam: &Camera, w: usize, h: usize) -> Canvas {
    let mut px = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let d = cam.ray(x as f64 + 0.5, y as f64 + 0.5).normalize();
            let sky = mix(SKY_LOW, SKY_TOP, (d.z.max(0.0) * 2.5).min(1.0) as f32);
            px.push(if d.z < -1e-6 {
                let t = -cam.eye.z / d.z;
                let hit = cam.eye + d * t;
                let check = ((hit.x / 0.5).floor() + (hit.y / 0.5).floor()) as i64 & 1 == 0;
                let floor = if check { FLOOR_A } else { FLOOR_B };
                mix(floor, SKY_LOW, (1.0 - (-t / 30.0).exp()) as f32)
            } else {
                sky
            });
        }
    }
    Canvas { w, h, px }
}

/// A polyline through world points, clipped at the camera.
fn path(cv: &mut Canvas, cam: &Camera, pts: &[Vector3<f64>], r: f64, c: Rgb, alpha: f32) {
    for seg in pts.windows(2) {
        if let (Some(a), Some(b)) = (cam.project(&seg[0]), cam.project(&seg[1])) {
            cv.line((a.0, a.1), (b.0, b.1), r, c, alpha);
        }
    }
}

fn circle(
    center: Vector3<f64>,
    a: Vector3<f64>,
    b: Vector3<f64>,
    r: f64,
    n: usize,
) -> Vec<Vector3<f64>> {
    (0..=n)
        .map(|k| {
            let t = k as f64 / n as f64 * std::f64::consts::TAU;
            center + (a * t.cos() + b * t.sin()) * r
        })
        .collect()
}

/// The frame of `s`, `w` × `h` pixels, RGB, row-major.
pub fn draw(s: &Scene, w: usize, h: usize) -> Vec<u8> {
    let cam = Camera::following(s.pos, s.goal, w, h);
    let mut cv = background(&cam, w, h);
    let px = |m: f64, depth: f64| (cam.focal * m / depth).max(0.6);

    if let Some((radius, _)) = s.fence {
        let ring = circle(Vector3::zeros(), Vector3::x(), Vector3::y(), radius, 180);
        path(&mut cv, &cam, &ring, 1.2, [0.75, 0.25, 0.2], 0.8);
    }
    // The shadow, straight below.
    let ground = Vector3::new(s.pos.x, s.pos.y, 0.0);
    let shadow: Vec<(f64, f64)> = circle(
        ground,
        Vector3::x(),
        Vector3::y(),
        ARM_M * VEHICLE_SCALE * 1.3,
        24,
    )
    .iter()
    .filter_map(|p| cam.project(p).map(|q| (q.0, q.1)))
    .collect();
    cv.polygon(
        &shadow,
        [0.1, 0.1, 0.1],
        (0.45 - 0.1 * s.pos.z).clamp(0.1, 0.45) as f32,
    );

    // The goal: a post from the floor and a ball; drawn before or after the vehicle by depth.
    let goal_depth = cam.project(&s.goal).map(|g| g.2).unwrap_or(f64::INFINITY);
    let draw_goal = |cv: &mut Canvas| {
        path(
            cv,
            &cam,
            &[Vector3::new(s.goal.x, s.goal.y, 0.0), s.goal],
            1.0,
            [0.1, 0.5, 0.2],
            0.7,
        );
        let ring = circle(
            Vector3::new(s.goal.x, s.goal.y, 0.0),
            Vector3::x(),
            Vector3::y(),
            0.1,
            32,
        );
        path(cv, &cam, &ring, 1.0, [0.1, 0.5, 0.2], 0.7);
        if let Some(g) = cam.project(&s.goal) {
            let r = px(0.04, g.2);
            cv.disc((g.0, g.1), r + 1.0, [0.05, 0.3, 0.1], 1.0);
            cv.disc((g.0, g.1), r, [0.2, 0.8, 0.35], 1.0);
        }
    };
    let vehicle_depth = cam.project(&s.pos).map(|p| p.2).unwrap_or(0.0);
    if goal_depth > vehicle_depth {
        draw_goal(&mut cv);
    }

    path(&mut cv, &cam, s.trail, 1.3, [0.95, 0.55, 0.1], 0.9);

    // The vehicle: arms centre to rotor, rotor discs in the body's plane, far parts first.
    let rot = s.att.to_rotation_matrix();
    let (bx, by) = (rot * Vector3::x(), rot * Vector3::y());
    let k = ARM_M * VEHICLE_SCALE / 2f64.sqrt();
    let mut rotors: Vec<(Vector3<f64>, bool)> =
        [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)]
            .iter()
            .map(|&(x, y)| (s.pos + (bx * x + by * y) * k, x > 0.0))
            .collect();
    rotors.sort_by(|a, b| {
        let d = |p: &Vector3<f64>| cam.project(p).map(|q| q.2).unwrap_or(0.0);
        d(&b.0).total_cmp(&d(&a.0))
    });
    let centre = cam.project(&s.pos);
    for (rotor, front) in &rotors {
        if let (Some(c), Some(r)) = (centre, cam.project(rotor)) {
            let colour = if *front {
                [0.8, 0.15, 0.1]
            } else {
                [0.15, 0.15, 0.18]
            };
            cv.line(
                (c.0, c.1),
                (r.0, r.1),
                px(0.006 * VEHICLE_SCALE, r.2),
                colour,
                1.0,
            );
        }
        let disc: Vec<(f64, f64)> = circle(*rotor, bx, by, ROTOR_M * VEHICLE_SCALE, 20)
            .iter()
            .filter_map(|p| cam.project(p).map(|q| (q.0, q.1)))
            .collect();
        cv.polygon(&disc, [0.85, 0.87, 0.9], 0.55);
        for pair in disc.windows(2) {
            cv.line(pair[0], pair[1], 0.6, [0.3, 0.3, 0.35], 0.8);
        }
    }
    if let Some(c) = centre {
        cv.disc(
            (c.0, c.1),
            px(0.012 * VEHICLE_SCALE, c.2),
            [0.1, 0.1, 0.12],
            1.0,
        );
    }
    if goal_depth <= vehicle_depth {
        draw_goal(&mut cv);
    }

    // The wind, pushing on the vehicle.
    let n = s.wind.norm();
    if n > 1e-4 {
        let dir = s.wind / n;
        let len = (n * WIND_M_PER_N).min(WIND_MAX_M);
        let tail = s.pos - dir * (len + 0.12);
        let head = s.pos - dir * 0.12;
        let side = {
            let c = dir.cross(&cam.f);
            if c.norm() < 1e-6 {
                cam.u
            } else {
                c.normalize()
            }
        };
        let barb = 0.25 * len.min(0.3);
        let blue = [0.1, 0.3, 0.85];
        path(&mut cv, &cam, &[tail, head], 1.6, blue, 0.9);
        path(
            &mut cv,
            &cam,
            &[head, head - dir * barb + side * barb * 0.6],
            1.6,
            blue,
            0.9,
        );
        path(
            &mut cv,
            &cam,
            &[head, head - dir * barb - side * barb * 0.6],
            1.6,
            blue,
            0.9,
        );
    }
    cv.bytes()
}

/// Appends `p` to a trail unless it is within `min_step` of the last point kept, so a trail
/// holds its shape in a few hundred points however long the flight.
pub fn extend_trail(trail: &mut Vec<Vector3<f64>>, p: Vector3<f64>, min_step: f64) {
    if !p.iter().all(|x| x.is_finite()) {
        return;
    }
    match trail.last() {
        Some(last) if (p - last).norm() < min_step => {}
        _ => trail.push(p),
    }
}
