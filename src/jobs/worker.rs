//! Worker tasks: claim, compute on the pool (lease kept alive meanwhile), finish in one
//! transaction; plus the reaper of expired leases.

use super::queue::{self, Claimed, Outcome};
use super::ComputeError;
use crate::api::AppState;
use crate::geometry::Profile;
use crate::store::measurements::{self, ComputeInput};
use crate::store::results::Computed;
use std::collections::HashMap;
use std::time::{Duration, Instant};
use tokio::sync::watch;
use tokio::task::JoinHandle;

/// Running workers; [`WorkerHandle::shutdown`] stops them gracefully.
#[derive(Debug)]
pub struct WorkerHandle {
    stop: watch::Sender<bool>,
    tasks: Vec<JoinHandle<()>>,
    owner_prefix: String,
    state: AppState,
}

impl WorkerHandle {
    /// Stops claiming new tasks at once (the chunks in hand go on); see [`Self::shutdown`].
    pub fn stop_claiming(&self) {
        let _ = self.stop.send(true);
    }

    /// Stops claiming, lets the chunks in hand finish for up to `grace`, then releases
    /// whatever is still leased to this process back to the queue.
    pub async fn shutdown(self, grace: Duration) {
        let _ = self.stop.send(true);
        let all = futures_util::future::join_all(self.tasks);
        if tokio::time::timeout(grace, all).await.is_err() {
            tracing::warn!("workers did not finish within {grace:?}; releasing their tasks");
        }
        match queue::release(&self.state.db, &self.owner_prefix).await {
            Ok(0) => {}
            Ok(n) => tracing::info!(released = n, "released tasks back to the queue"),
            Err(e) => tracing::error!(error = %e, "could not release tasks"),
        }
    }
}

/// Starts the claim loops and the reaper. Two claim loops per compute thread keep the pool
/// busy while another chunk is being written.
pub fn start_workers(state: &AppState) -> WorkerHandle {
    let (stop, stop_rx) = watch::channel(false);
    let owner_prefix = format!("{}-", crate::store::random_hex(6));
    let loops = (state.compute.threads() * 2).max(2);
    let mut tasks = Vec::with_capacity(loops + 1);
    for i in 0..loops {
        let owner = format!("{owner_prefix}{i}");
        tasks.push(tokio::spawn(claim_loop(
            state.clone(),
            owner,
            stop_rx.clone(),
        )));
    }
    tasks.push(tokio::spawn(reaper(state.clone(), stop_rx)));
    WorkerHandle {
        stop,
        tasks,
        owner_prefix,
        state: state.clone(),
    }
}

async fn reaper(state: AppState, mut stop: watch::Receiver<bool>) {
    let every = Duration::from_secs((state.config.lease_secs / 2).max(1));
    loop {
        match queue::reap(&state.db, state.config.max_attempts).await {
            Ok((0, 0)) => {}
            Ok((requeued, failed)) => {
                tracing::warn!(requeued, failed, "expired leases reaped");
                state.queue_notify.notify_waiters();
            }
            Err(e) => tracing::error!(error = %e, "reaper failed"),
        }
        tokio::select! {
            _ = tokio::time::sleep(every) => {}
            _ = stop.changed() => return,
        }
    }
}

async fn claim_loop(state: AppState, owner: String, mut stop: watch::Receiver<bool>) {
    let cfg = state.config.clone();
    loop {
        if *stop.borrow() {
            return;
        }
        // Registered before claiming, so a notification between an empty claim and the wait is not lost.
        let notified = state.queue_notify.notified();
        tokio::pin!(notified);
        notified.as_mut().enable();
        match queue::claim(&state.db, &owner, cfg.claim_batch, cfg.lease_secs).await {
            Ok(tasks) if tasks.is_empty() => {
                tokio::select! {
                    _ = &mut notified => {}
                    _ = tokio::time::sleep(Duration::from_millis(500)) => {}
                    _ = stop.changed() => return,
                }
            }
            Ok(tasks) => {
                if let Err(e) = process(&state, &owner, tasks).await {
                    // The leases run out and the reaper re-queues the tasks.
                    tracing::error!(error = %e, owner, "finishing a chunk failed");
                    tokio::time::sleep(Duration::from_millis(200)).await;
                }
            }
            Err(e) => {
                tracing::error!(error = %e, "claiming failed");
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                    _ = stop.changed() => return,
                }
            }
        }
    }
}

/// Computes one measurement: the configured speeds plus the section's line speed.
fn compute_one(
    compute: &super::Compute,
    speeds: &[f64],
    input: &ComputeInput,
) -> (Result<Computed, ComputeError>, f64) {
    let start = Instant::now();
    let mut speeds = speeds.to_vec();
    speeds.push(input.line_speed_kmh);
    speeds.sort_by(f64::total_cmp);
    speeds.dedup();
    let profile = Profile {
        x0_mm: input.x0_mm,
        dx_mm: input.sample_interval_mm,
        z_mm: input.heights_mm.clone(),
    };
    let r = compute
        .analyze(&input.params, &profile, &speeds)
        .map(|analysis| Computed {
            measurement_id: input.measurement_id.clone(),
            line_speed_kmh: input.line_speed_kmh,
            analysis,
        });
    (r, start.elapsed().as_secs_f64())
}

async fn process(
    state: &AppState,
    owner: &str,
    tasks: Vec<Claimed>,
) -> Result<(), crate::store::StoreError> {
    let cfg = &state.config;
    let ids: Vec<String> = tasks.iter().map(|t| t.measurement_id.clone()).collect();
    let mut inputs: HashMap<String, Result<ComputeInput, String>> = HashMap::new();
    for r in measurements::load_for_compute(&state.db, &ids).await? {
        match r {
            Ok(i) => {
                inputs.insert(i.measurement_id.clone(), Ok(i));
            }
            Err((id, e)) => {
                inputs.insert(id, Err(e.to_string()));
            }
        }
    }
    let ok_inputs: Vec<ComputeInput> = inputs
        .values()
        .filter_map(|r| r.as_ref().ok().cloned())
        .collect();
    let speeds = cfg.speeds_kmh.clone();
    let work = state.compute.run(move |c| {
        let out = c.par_map(&ok_inputs, |i| compute_one(c, &speeds, i));
        ok_inputs
            .iter()
            .map(|i| i.measurement_id.clone())
            .zip(out)
            .collect::<Vec<_>>()
    });
    tokio::pin!(work);
    let task_ids: Vec<i64> = tasks.iter().map(|t| t.task_id).collect();
    let mut tick = tokio::time::interval(Duration::from_secs((cfg.lease_secs / 3).max(1)));
    tick.tick().await; // the first tick is immediate
    let computed = loop {
        tokio::select! {
            r = &mut work => break r,
            _ = tick.tick() => {
                if let Err(e) = queue::extend(&state.db, owner, &task_ids, cfg.lease_secs).await {
                    tracing::warn!(error = %e, "extending leases failed");
                }
            }
        }
    };
    let mut by_id: HashMap<String, Result<Computed, String>> = HashMap::new();
    match computed {
        Ok(list) => {
            for (id, (r, secs)) in list {
                state.metrics.observe_computation(secs, r.is_ok());
                by_id.insert(id, r.map_err(|e| e.to_string()));
            }
        }
        Err(e) => {
            for id in &ids {
                by_id.insert(id.clone(), Err(e.to_string()));
            }
        }
    }
    let outcomes: Vec<(Claimed, Outcome)> = tasks
        .into_iter()
        .map(|t| {
            // Two tasks of one measurement in one chunk (an upload's and a re-computation's,
            // queued before either was claimed) share its one computation: both are finished
            // with it, and `finish` writes the results for the newer task only.
            let outcome = match (
                by_id.get(&t.measurement_id).cloned(),
                inputs.get(&t.measurement_id),
            ) {
                (Some(Ok(c)), _) => Outcome::Done(c),
                (Some(Err(e)), _) => Outcome::Failed(e),
                (None, Some(Err(e))) => Outcome::Failed(e.clone()),
                (None, _) => Outcome::Failed("the measurement is not stored".to_string()),
            };
            (t, outcome)
        })
        .collect();
    queue::finish(&state.db, owner, &outcomes, cfg.max_attempts).await?;
    Ok(())
}
