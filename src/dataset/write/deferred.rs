//! A shape labelled and written plane by plane: its planes labelled a range at a time within
//! its memory share, each range encoded into the points chunks before the next.

use super::points::PointsChunks;
use super::record::{Deferred, ShapeRecord, human_bytes};
use crate::field::label::Planes;
use parquet::errors::ParquetError;

/// Why a shape written plane by plane stopped.
pub enum DeferredError {
    /// Encoding failed.
    Parquet(ParquetError),
    /// A range of planes would pass the shape's memory share.
    OverLimit {
        /// The shape.
        shape: String,
        /// What would not fit, and the limit.
        message: String,
    },
}

impl PointsChunks {
    /// Labels a deferred shape a range of planes at a time (on `label_pool`), each range as
    /// large as its share allows once the fixed bytes and the rows encoded so far are
    /// counted, and encodes it before the next. Sets the record's counts and adds the
    /// labelling time.
    pub fn push_deferred(
        &mut self,
        pool: Option<&rayon::ThreadPool>,
        label_pool: &rayon::ThreadPool,
        record: &mut ShapeRecord,
        d: Deferred,
    ) -> std::result::Result<(), DeferredError> {
        let t = std::time::Instant::now();
        let index = &d.labeller.index;
        let n = index.planes();
        let share = d.limit.bytes();
        let (mut z, mut counts) = (0u32, [0u64; 3]);
        while z < n {
            let encoded = self.memory_size();
            let avail = share.saturating_sub(d.fixed + encoded);
            let (mut end, mut bytes) = (z, 0u64);
            while end < n && bytes + index.plane_bytes(end) <= avail {
                bytes += index.plane_bytes(end);
                end += 1;
            }
            if end == z {
                return Err(DeferredError::OverLimit {
                    shape: record.shape_id.clone(),
                    message: format!(
                        "{}: does not fit in {} even plane by plane: plane {z} of {n} \
                         needs up to {} to label, and the mesh, octree and column writers ({}) \
                         and the rows encoded so far ({}, planes 0..{z}) leave {}; raise \
                         --max-memory, lower --in-flight or --depth",
                        record.source,
                        d.limit,
                        human_bytes(index.plane_bytes(z)),
                        human_bytes(d.fixed),
                        human_bytes(encoded),
                        human_bytes(avail)
                    ),
                });
            }
            let planes: Planes = label_pool.install(|| d.labeller.label(z..end));
            for (a, b) in counts.iter_mut().zip(planes.counts()) {
                *a += b;
            }
            self.push(pool, planes.runs())
                .map_err(DeferredError::Parquet)?;
            z = end;
        }
        record.counts = counts;
        let secs = t.elapsed().as_secs_f64();
        record.times.label += secs;
        record.times.total += secs;
        Ok(())
    }
}
