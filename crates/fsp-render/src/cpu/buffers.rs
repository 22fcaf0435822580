//! Buffers kept between renders: the render outputs handed back by [`recycle`] and the pools
//! the rasteriser's sample buffers come from, so that a loop of renders of about the same size
//! does not allocate (and have the system zero) fresh ones each time.

use std::sync::Mutex;

use crate::types::{RenderOutput, Viewport, NO_TRIANGLE};

/// Most buffers kept in a pool (one per raster piece of a render, one per thread).
const POOL_BUFFERS: usize = 8;
/// Largest buffer kept in a pool, in samples (24 bytes each): 2^18 is a 512² viewport.
const POOL_MAX_SAMPLES: usize = 1 << 18;

/// Render outputs handed back by [`recycle`], for [`super::render`]'s next outputs.
static OUTPUTS: Mutex<Vec<RenderOutput>> = Mutex::new(Vec::new());

/// Hands a render's buffers back for the next [`super::render`] to fill, instead of that render
/// allocating (and the system zeroing) fresh ones: what a loop of renders of about the same
/// size, like the tracker's, saves by calling it when it is done with each output. Dropping an
/// output instead is always fine.
pub fn recycle(out: RenderOutput) {
    let n = out.colour.len();
    keep(&OUTPUTS, out, n);
}

/// A buffer set kept in `pool`, if there is one.
pub(super) fn kept<T>(pool: &Mutex<Vec<T>>) -> Option<T> {
    pool.lock().unwrap_or_else(|e| e.into_inner()).pop()
}

/// Keeps `item` (buffers of `samples` entries) in `pool` for a later render, unless the pool is
/// full or the buffers are large.
pub(super) fn keep<T>(pool: &Mutex<Vec<T>>, item: T, samples: usize) {
    if samples > POOL_MAX_SAMPLES {
        return;
    }
    let mut pool = pool.lock().unwrap_or_else(|e| e.into_inner());
    if pool.len() < POOL_BUFFERS {
        pool.push(item);
    }
}

/// `v` as `n` copies of `value`, in its own allocation.
pub(super) fn refill<T: Clone>(v: &mut Vec<T>, n: usize, value: T) {
    v.clear();
    v.resize(n, value);
}

/// [`RenderOutput::empty`] of `vp`, in recycled buffers when there are some; without `ids`
/// the triangle ids and barycentrics are left for the caller to replace.
pub(super) fn empty_output(vp: Viewport, ids: bool) -> RenderOutput {
    let Some(mut out) = kept(&OUTPUTS) else {
        return RenderOutput::empty(vp);
    };
    let n = vp.area();
    out.viewport = vp;
    refill(&mut out.colour, n, [0.0; 3]);
    refill(&mut out.coverage, n, 0.0);
    if ids {
        refill(&mut out.triangle, n, NO_TRIANGLE);
        refill(&mut out.bary, n, [0.0; 3]);
    }
    out
}
