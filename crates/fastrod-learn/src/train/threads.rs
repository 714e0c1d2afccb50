//! The lock-step threads of one network's epoch: the samples of every batch split over
//! threads kept for the whole epoch, their gradients added in a fixed order.

use std::sync::RwLock;

use super::step::Chunk;
use super::trainer::Trainer;
use crate::LearnError;
use crate::lockstep::{Claims, Lockstep};
use crate::network::{InferenceNet, Mlp};
use crate::progress::{Progress, ProgressEvent, report};

/// Pieces a batch is cut into per thread when several threads train one network.
pub(super) const PIECES_PER_THREAD: usize = 2;

impl Trainer<'_, '_> {
    /// [`epoch`](Self::epoch) on `threads` threads kept for the whole epoch. Every step
    /// cuts its batch into [`PIECES_PER_THREAD`] contiguous pieces per thread; the threads
    /// claim pieces one at a time (an atomic counter tagged with the step) and run forward,
    /// physics and backward of each into that piece's gradient buffer, so that a thread
    /// that is slowed down (a loaded machine) leaves its pieces to the others. The calling
    /// thread then adds the pieces' gradients in piece order (the result does not depend
    /// on which thread ran which piece) within Adam's pass and starts the next step. The
    /// threads wait for each other by spinning before they park ([`Lockstep`]), because a
    /// step takes only ~0.1–0.3 ms and waking a sleeping thread (what a thread pool's join
    /// costs once its workers have gone idle) took 20–80 µs per step on a 2-core VM.
    pub(super) fn epoch_in_lockstep(
        &mut self,
        epoch: usize,
        losses: &mut Vec<f64>,
        progress: Option<Progress<'_>>,
    ) -> Result<(), LearnError> {
        let Trainer {
            setup,
            net,
            fast,
            adam,
            chunks,
            order,
            batch_size,
            pieces,
            ..
        } = self;
        let ctx = &setup.ctx;
        let (order, batch_size, pieces) = (&order[..], *batch_size, &pieces[..]);
        let steps = order.len().div_ceil(batch_size);
        let batch_of =
            |step: usize| &order[step * batch_size..((step + 1) * batch_size).min(order.len())];
        let piece_of = |len: usize, p: usize| {
            let part = len.div_ceil(pieces.len());
            (p * part).min(len)..((p + 1) * part).min(len)
        };
        let claims = Claims::new();
        // run the pieces of `step` that are still free on `chunk`
        let work = |chunk: &mut Chunk<f32>,
                    step: usize,
                    shared: &RwLock<(&mut Mlp<f32>, &mut InferenceNet<f32>)>,
                    sync: &Lockstep| {
            let batch = batch_of(step);
            while let Some(p) = claims.claim(step, pieces.len()) {
                {
                    let guard = shared.read().expect("no panic while held");
                    let mut piece = pieces[p].lock().expect("no panic while held");
                    let (grad, loss) = &mut *piece;
                    *loss = chunk.loss_and_gradient_into(
                        guard.0,
                        guard.1,
                        ctx,
                        &batch[piece_of(batch.len(), p)],
                        1.0 / batch.len() as f64,
                        grad,
                    );
                }
                sync.finish();
            }
        };
        let (first, rest) = chunks.split_first_mut().expect("one chunk per thread");
        let shared = RwLock::new((&mut *net, &mut *fast));
        let sync = Lockstep::new();
        std::thread::scope(|scope| {
            let handles: Vec<_> = rest
                .iter_mut()
                .map(|chunk| {
                    let (sync, shared, work) = (&sync, &shared, &work);
                    scope.spawn(move || {
                        let mut seen = 0;
                        while let Some(step) = sync.next_step(&mut seen) {
                            work(chunk, step, shared, sync);
                        }
                    })
                })
                .collect();
            let _stop = sync.stop_on_drop(&handles);
            for step in 0..steps {
                claims.open(step);
                sync.start(step, &handles);
                work(first, step, &shared, &sync);
                sync.wait_for(pieces.len(), &handles);
                let slots: Vec<_> = pieces
                    .iter()
                    .map(|p| p.lock().expect("no panic while held"))
                    .collect();
                let batch = batch_of(step);
                let loss = slots.iter().map(|s| s.1).sum::<f64>() / batch.len() as f64;
                if !loss.is_finite() {
                    return Err(LearnError::Diverged { epoch, loss });
                }
                let parts: Vec<&[f32]> = slots.iter().map(|s| &s.0[..]).collect();
                let mut guard = shared.write().expect("no panic while held");
                let (net, fast) = &mut *guard;
                adam.step_parts(net.params_mut(), &parts);
                fast.refresh(net);
                drop(guard);
                drop(parts);
                drop(slots);
                losses.push(loss);
                report(progress, ProgressEvent::Advance(1));
            }
            Ok(())
        })
    }
}
