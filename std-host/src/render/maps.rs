//! Step 1b of an iteration: the light pass's photons split into the caustic and diffuse
//! maps, put in bucket order and given their hash grids (in owned, reusable buffers).

use bdpm_core::photon::{GridBlock, GridBuffers, GridError, HashGrid, Photon, PhotonKind};
use bdpm_core::transport::{AreaDirect, gathered_direct_or_caustic};

/// Splits the photons into the caustic map (gathered DIRECT and CAUSTIC) and the diffuse
/// map, keeping path order. Photons neither map gathers are dropped here (none are stored
/// under a fixed strategy).
pub(crate) fn split_maps(
    photons: &[Photon],
    area_direct: AreaDirect,
) -> (Vec<Photon>, Vec<Photon>) {
    let n_caustic = photons
        .iter()
        .filter(|p| gathered_direct_or_caustic(p, area_direct))
        .count();
    let n_diffuse = photons
        .iter()
        .filter(|p| p.kind() == PhotonKind::Diffuse)
        .count();
    let mut caustic = Vec::with_capacity(n_caustic);
    let mut diffuse = Vec::with_capacity(n_diffuse);
    for p in photons {
        if p.kind() == PhotonKind::Diffuse {
            diffuse.push(*p);
        } else if gathered_direct_or_caustic(p, area_direct) {
            caustic.push(*p);
        }
    }
    (caustic, diffuse)
}

/// `photons` reordered into the bucket order of a grid of `radius` (photons the grid rejects,
/// with non-finite positions, are dropped), so that a grid built over the result reads each
/// bucket's records sequentially ([`HashGrid::slot_photons`]). Deterministic.
///
/// # Errors
/// The grid's error.
pub fn bucket_order(photons: Vec<Photon>, radius: f32) -> Result<Vec<Photon>, GridError> {
    if photons.is_empty() {
        return Ok(photons);
    }
    let mut storage = GridStorage::new(photons.len());
    let grid = storage.build(&photons, radius)?;
    Ok(grid.slot_photons().map(|i| photons[i as usize]).collect())
}

/// Owned buffers of one hash grid.
#[derive(Debug, Default)]
pub struct GridStorage {
    cell_end: Vec<u32>,
    blocks: Vec<GridBlock>,
}

impl GridStorage {
    /// Buffers for `n` photons (nothing allocated for 0).
    pub fn new(n: usize) -> Self {
        if n == 0 {
            return Self::default();
        }
        let req = HashGrid::requirements(n);
        Self {
            cell_end: vec![0; req.table_len],
            // Zeroed by the allocator (lazily, page by page), not by a fill loop.
            blocks: bytemuck::zeroed_vec(req.blocks),
        }
    }

    /// Builds the grid over `photons` in these buffers.
    ///
    /// # Errors
    /// The core's grid error.
    pub fn build<'a>(
        &'a mut self,
        photons: &'a [Photon],
        radius: f32,
    ) -> Result<HashGrid<'a>, GridError> {
        HashGrid::build(
            photons,
            radius,
            GridBuffers {
                cell_end: &mut self.cell_end,
                blocks: &mut self.blocks,
            },
        )
    }
}
