use super::{Bounds, Point, Vector};
use nalgebra::Isometry3;

/// One AprilTag marker: its id and the 3D position of its centre (mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tag {
    pub id: u32,
    pub centre: Point,
    /// The tag's outward face normal, when the detector gives one.
    pub normal: Option<Vector>,
}

/// Why a list of tags is not a valid tag set.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TagSetError {
    #[error("tag id {id} appears twice; each marker must be listed once")]
    DuplicateId { id: u32 },
    #[error("tag {id} has a non-finite coordinate")]
    NonFinite { id: u32 },
}

/// Tags sorted by id, each id once.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TagSet {
    tags: Vec<Tag>,
}

impl TagSet {
    pub fn new(mut tags: Vec<Tag>) -> Result<TagSet, TagSetError> {
        if let Some(bad) = tags
            .iter()
            .find(|t| !(t.centre.x.is_finite() && t.centre.y.is_finite() && t.centre.z.is_finite()))
        {
            return Err(TagSetError::NonFinite { id: bad.id });
        }
        tags.sort_by_key(|t| t.id);
        if let Some(w) = tags.windows(2).find(|w| w[0].id == w[1].id) {
            return Err(TagSetError::DuplicateId { id: w[0].id });
        }
        Ok(TagSet { tags })
    }

    pub fn len(&self) -> usize {
        self.tags.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tags.is_empty()
    }

    /// Tags in increasing id order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &Tag> {
        self.tags.iter()
    }

    pub fn as_slice(&self) -> &[Tag] {
        &self.tags
    }

    pub fn get(&self, id: u32) -> Option<&Tag> {
        self.tags
            .binary_search_by_key(&id, |t| t.id)
            .ok()
            .map(|i| &self.tags[i])
    }

    pub fn bounds(&self) -> Option<Bounds> {
        Bounds::of_points(self.tags.iter().map(|t| &t.centre))
    }

    /// Moves every tag by `new_from_old`.
    pub fn transform(&mut self, new_from_old: &Isometry3<f64>) {
        for t in &mut self.tags {
            t.centre = new_from_old * t.centre;
            t.normal = t.normal.map(|n| new_from_old.rotation * n);
        }
    }

    pub fn scale(&mut self, factor: f64) {
        for t in &mut self.tags {
            t.centre.coords *= factor;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tag(id: u32, x: f64) -> Tag {
        Tag {
            id,
            centre: Point::new(x, 0.0, 0.0),
            normal: None,
        }
    }

    #[test]
    fn sorted_and_looked_up() {
        let set = TagSet::new(vec![tag(5, 1.0), tag(2, 2.0)]).unwrap();
        let ids: Vec<_> = set.iter().map(|t| t.id).collect();
        assert_eq!(ids, [2, 5]);
        assert_eq!(set.get(5).unwrap().centre.x, 1.0);
        assert!(set.get(3).is_none());
    }

    #[test]
    fn duplicates_rejected() {
        let err = TagSet::new(vec![tag(1, 0.0), tag(1, 2.0)]).unwrap_err();
        assert_eq!(err, TagSetError::DuplicateId { id: 1 });
    }
}
