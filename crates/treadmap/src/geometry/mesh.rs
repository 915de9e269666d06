use super::{Point, PointCloud, Vector, is_finite_point};

/// A triangle mesh: a point cloud of vertices (with their normals and fields) plus faces.
///
/// A mesh with no faces is a point cloud; readers return this type for both.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriangleMesh {
    pub vertices: PointCloud,
    /// Vertex indices, counter-clockwise seen from the side the face normal points to.
    pub faces: Vec<[u32; 3]>,
}

impl TriangleMesh {
    pub fn new(vertices: PointCloud, faces: Vec<[u32; 3]>) -> Self {
        TriangleMesh { vertices, faces }
    }

    pub fn from_cloud(vertices: PointCloud) -> Self {
        TriangleMesh {
            vertices,
            faces: Vec::new(),
        }
    }

    pub fn positions(&self) -> &[Point] {
        &self.vertices.positions
    }

    /// The three corners of face `face`.
    pub fn triangle(&self, face: usize) -> [Point; 3] {
        let [a, b, c] = self.faces[face];
        let p = &self.vertices.positions;
        [p[a as usize], p[b as usize], p[c as usize]]
    }

    /// Unnormalised face normal (twice the area, along the right-hand normal).
    pub fn face_area_vector(&self, face: usize) -> Vector {
        let [a, b, c] = self.triangle(face);
        (b - a).cross(&(c - a))
    }

    /// Total surface area (mm²).
    pub fn area(&self) -> f64 {
        (0..self.faces.len())
            .map(|f| 0.5 * self.face_area_vector(f).norm())
            .sum()
    }

    /// The first face that names a vertex the mesh does not have: (face, index).
    pub fn first_bad_index(&self) -> Option<(usize, u32)> {
        let n = self.vertices.len();
        self.faces
            .iter()
            .enumerate()
            .find_map(|(f, face)| face.iter().find(|&&i| i as usize >= n).map(|&bad| (f, bad)))
    }

    /// Area-weighted vertex normals from the faces (zero vector for unused vertices).
    pub fn vertex_normals_from_faces(&self) -> Vec<Vector> {
        let mut normals = vec![Vector::zeros(); self.vertices.len()];
        for (f, face) in self.faces.iter().enumerate() {
            let n = self.face_area_vector(f);
            for &i in face {
                normals[i as usize] += n;
            }
        }
        for n in &mut normals {
            let len = n.norm();
            if len > 0.0 {
                *n /= len;
            }
        }
        normals
    }

    pub fn memory_bytes(&self) -> usize {
        self.vertices.memory_bytes() + self.faces.capacity() * std::mem::size_of::<[u32; 3]>()
    }

    /// The mesh without its vertices that have a NaN or infinite coordinate (an organized
    /// scan's unmatched pixels) and without the faces that use one: the vertices kept keep
    /// their order, normals and fields, and the faces are re-indexed to them.
    pub fn without_non_finite(&self) -> TriangleMesh {
        let positions = &self.vertices.positions;
        let kept: Vec<usize> = (0..positions.len())
            .filter(|&i| is_finite_point(&positions[i]))
            .collect();
        let mut new_index = vec![u32::MAX; positions.len()];
        for (new, &old) in kept.iter().enumerate() {
            new_index[old] = new as u32;
        }
        let faces = self
            .faces
            .iter()
            .map(|face| face.map(|i| new_index[i as usize]))
            .filter(|face| face.iter().all(|&i| i != u32::MAX))
            .collect();
        TriangleMesh::new(self.vertices.select(&kept), faces)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> TriangleMesh {
        let cloud = PointCloud::from_positions(vec![
            Point::new(0.0, 0.0, 0.0),
            Point::new(2.0, 0.0, 0.0),
            Point::new(2.0, 2.0, 0.0),
            Point::new(0.0, 2.0, 0.0),
        ]);
        TriangleMesh::new(cloud, vec![[0, 1, 2], [0, 2, 3]])
    }

    #[test]
    fn area_and_normals() {
        let mesh = square();
        assert!((mesh.area() - 4.0).abs() < 1e-12);
        for n in mesh.vertex_normals_from_faces() {
            assert!((n - Vector::z()).norm() < 1e-12);
        }
    }

    #[test]
    fn non_finite_vertices_go_with_their_faces() {
        use crate::geometry::ScalarField;
        use crate::geometry::ScalarType;
        // A 3 × 2 pixel grid, vertices 2 and 5 unmatched.
        let nan = f64::NAN;
        let mut cloud = PointCloud::from_positions(vec![
            Point::new(0.0, 0.0, 0.0),
            Point::new(1.0, 0.0, 0.0),
            Point::new(nan, nan, nan),
            Point::new(0.0, 1.0, 0.0),
            Point::new(1.0, 1.0, 0.0),
            Point::new(f64::INFINITY, 1.0, 0.0),
        ]);
        cloud.normals = Some((0..6).map(|i| Vector::new(0.0, 0.0, i as f64)).collect());
        cloud.set_field(ScalarField::new(
            "pixel",
            ScalarType::U32,
            (0..6).map(f64::from).collect(),
        ));
        let faces = vec![[0, 1, 3], [1, 4, 3], [1, 2, 4], [2, 5, 4]];
        let kept = TriangleMesh::new(cloud, faces).without_non_finite();
        assert_eq!(kept.vertices.len(), 4);
        assert!(kept.vertices.is_consistent());
        assert_eq!(
            kept.vertices.field("pixel").unwrap().values,
            [0.0, 1.0, 3.0, 4.0]
        );
        let normals = kept.vertices.normals.as_ref().unwrap();
        assert_eq!(normals[3], Vector::new(0.0, 0.0, 4.0));
        assert_eq!(kept.faces, [[0, 1, 2], [1, 3, 2]]);
        assert_eq!(kept.vertices.first_non_finite(), None);
    }

    #[test]
    fn bad_index_found() {
        let mut mesh = square();
        assert_eq!(mesh.first_bad_index(), None);
        mesh.faces.push([0, 1, 7]);
        assert_eq!(mesh.first_bad_index(), Some((2, 7)));
    }
}
