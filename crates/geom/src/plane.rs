//! Planes in 3D: `normal · X = d` with a unit normal, from three points or fitted by total least
//! squares, distances and ray intersections.

use nalgebra::{Matrix3, Point3, Vector3};

/// The plane `normal · X = d` (unit `normal`; `d` in the points' units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// Offset along the normal.
    pub d: f64,
}

impl Plane {
    /// The plane through three points, `None` when they are (nearly) collinear.
    pub fn through(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> Option<Self> {
        let n = (b - a).cross(&(c - a));
        let scale = (b - a).norm_squared().max((c - a).norm_squared());
        (n.norm_squared() > 1e-20 * scale * scale).then(|| {
            let normal = n.normalize();
            Self { normal, d: normal.dot(&a.coords) }
        })
    }

    /// Total least squares fit (the centroid and the covariance's least eigenvector), `None` for
    /// fewer than three points or when they are collinear.
    pub fn fit<'a>(points: impl IntoIterator<Item = &'a Point3<f64>> + Clone) -> Option<Self> {
        let (mut sum, mut n) = (Vector3::zeros(), 0usize);
        for p in points.clone() {
            sum += p.coords;
            n += 1;
        }
        if n < 3 {
            return None;
        }
        let centroid = sum / n as f64;
        let mut cov = Matrix3::zeros();
        for p in points {
            let v = p.coords - centroid;
            cov += v * v.transpose();
        }
        let eig = cov.symmetric_eigen();
        let mut order = [0, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let [_, mid, high] = order.map(|i| eig.eigenvalues[i]);
        // Collinear points spread along one direction only.
        if mid.partial_cmp(&(1e-12 * high)) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let normal = eig.eigenvectors.column(order[0]).into_owned().normalize();
        normal.iter().all(|v| v.is_finite()).then(|| Self { normal, d: normal.dot(&centroid) })
    }

    /// Signed distance of `p` (positive on the normal's side).
    pub fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        self.normal.dot(&p.coords) - self.d
    }

    /// The same plane with its normal turned towards `p` (unchanged when `p` is on it).
    pub fn facing(self, p: &Point3<f64>) -> Self {
        if self.signed_distance(p) < 0.0 {
            Self { normal: -self.normal, d: -self.d }
        } else {
            self
        }
    }

    /// Where the ray `origin + s·direction` (s > 0) meets the plane, `None` when it runs
    /// parallel to it or away from it.
    pub fn intersect(&self, origin: &Point3<f64>, direction: &Vector3<f64>) -> Option<Point3<f64>> {
        let denom = self.normal.dot(direction);
        let s = -self.signed_distance(origin) / denom;
        (denom.abs() > 1e-12 * direction.norm() && s > 0.0 && s.is_finite()).then(|| origin + direction * s)
    }

    /// `p` moved along the normal onto the plane.
    pub fn project(&self, p: &Point3<f64>) -> Point3<f64> {
        p - self.normal * self.signed_distance(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_points_fit_and_ray_agree_on_a_tilted_plane() {
        let normal = Vector3::new(0.2, -0.1, 1.0).normalize();
        let truth = Plane { normal, d: 0.75 };
        let basis_u = normal.cross(&Vector3::x()).normalize();
        let basis_v = normal.cross(&basis_u);
        let on = |u: f64, v: f64| Point3::from(normal * 0.75 + basis_u * u + basis_v * v);
        let p = Plane::through(&on(0.0, 0.0), &on(1.0, 0.0), &on(0.0, 1.0))
            .unwrap()
            .facing(&Point3::new(0.0, 0.0, 9.0));
        assert!((p.normal - normal).norm() < 1e-12 && (p.d - 0.75).abs() < 1e-12);
        let pts: Vec<Point3<f64>> = (0..50).map(|i| on((i % 7) as f64 * 0.3, (i / 7) as f64 * 0.2)).collect();
        let fit = Plane::fit(&pts).unwrap().facing(&Point3::new(0.0, 0.0, 9.0));
        assert!((fit.normal - normal).norm() < 1e-9 && (fit.d - 0.75).abs() < 1e-9);
        let hit = truth.intersect(&Point3::new(0.3, 0.2, 3.0), &Vector3::new(0.1, 0.0, -1.0)).unwrap();
        assert!(truth.signed_distance(&hit).abs() < 1e-12);
        assert!(truth.intersect(&Point3::new(0.3, 0.2, 3.0), &Vector3::new(0.0, 0.0, 1.0)).is_none());
        assert!((truth.signed_distance(&truth.project(&Point3::new(1.0, 2.0, 3.0)))).abs() < 1e-12);
    }

    #[test]
    fn collinear_points_have_no_plane() {
        let line: Vec<Point3<f64>> = (0..5).map(|i| Point3::new(i as f64, 2.0 * i as f64, 0.5)).collect();
        assert!(Plane::through(&line[0], &line[1], &line[2]).is_none());
        assert!(Plane::fit(&line).is_none());
        assert!(Plane::fit(&line[..2]).is_none());
    }
}
