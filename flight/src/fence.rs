//! The geofence: a cylinder about home (a horizontal radius and a ceiling) above the floor. A goal
//! outside is refused, the vehicle outside is a breach (the mode machine holds, then lands), and no
//! planner target can leave it: the RL step pulls every target inside by a margin first.

use nalgebra::Vector3;

/// A cylinder about home: |(x, y)| ≤ radius, 0 ≤ z ≤ alt [m, ENU from home].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fence {
    pub radius_m: f64,
    pub alt_m: f64,
}

impl Fence {
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        p.xy().norm() <= self.radius_m && p.z >= 0.0 && p.z <= self.alt_m
    }

    /// How far outside the fence `p` is [m]: past the radius or above the ceiling, whichever is
    /// more (0 inside; the floor is not a wall).
    pub fn excess(&self, p: &Vector3<f64>) -> f64 {
        (p.xy().norm() - self.radius_m)
            .max(p.z - self.alt_m)
            .max(0.0)
    }

    /// The nearest point to `p` inside the fence shrunk by `margin` (the floor is not shrunk: the
    /// vehicle may rest on it). A non-finite `p` maps to home.
    pub fn clamp(&self, p: &Vector3<f64>, margin: f64) -> Vector3<f64> {
        if !p.iter().all(|x| x.is_finite()) {
            return Vector3::zeros();
        }
        let r = (self.radius_m - margin).max(0.0);
        let h = p.xy().norm();
        let xy = if h > r { p.xy() * (r / h) } else { p.xy() };
        let z = p.z.clamp(0.0, (self.alt_m - margin).max(0.0));
        Vector3::new(xy.x, xy.y, z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inside_outside_and_clamping() {
        let f = Fence {
            radius_m: 5.0,
            alt_m: 3.0,
        };
        assert!(
            f.contains(&Vector3::new(3.0, 4.0, 3.0)),
            "on the boundary is inside"
        );
        assert!(!f.contains(&Vector3::new(3.0, 4.1, 1.0)));
        assert!(!f.contains(&Vector3::new(0.0, 0.0, 3.01)));
        assert!(!f.contains(&Vector3::new(0.0, 0.0, -0.01)));
        assert_eq!(f.excess(&Vector3::new(3.0, 4.0, 1.0)), 0.0);
        assert!((f.excess(&Vector3::new(6.0, 8.0, 1.0)) - 5.0).abs() < 1e-12);
        assert!((f.excess(&Vector3::new(0.0, 0.0, 3.5)) - 0.5).abs() < 1e-12);
        let c = f.clamp(&Vector3::new(6.0, 8.0, 9.0), 0.5);
        assert!((c - Vector3::new(2.7, 3.6, 2.5)).norm() < 1e-12, "{c:?}");
        assert_eq!(
            f.clamp(&Vector3::new(1.0, 1.0, 1.0), 0.5),
            Vector3::new(1.0, 1.0, 1.0)
        );
        assert_eq!(
            f.clamp(&Vector3::new(1.0, 1.0, -2.0), 0.5).z,
            0.0,
            "down to the floor"
        );
        assert_eq!(
            f.clamp(&Vector3::new(f64::NAN, 0.0, 1.0), 0.5),
            Vector3::zeros()
        );
    }
}
