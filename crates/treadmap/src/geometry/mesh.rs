use super::{Point, PointCloud, Vector};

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
    fn bad_index_found() {
        let mut mesh = square();
        assert_eq!(mesh.first_bad_index(), None);
        mesh.faces.push([0, 1, 7]);
        assert_eq!(mesh.first_bad_index(), Some((2, 7)));
    }
}
