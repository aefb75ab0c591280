//! Worker tasks: claim, compute on the pool (lease kept alive meanwhile), hand the outcomes
//! to the writer; the writer, which owns the workers' one database connection, commits them;
//! plus the reaper of expired leases.
//!
//! Why one writer: SQLite has one write lock per database. When every claim loop wrote on
//! its own, the loops and the uploads took turns through SQLite's busy handler, which polls
//! with sleeps of up to 100 ms: uploads stalled for 0.5–1.4 s and the compute pool sat idle
//! most of the time. Now the workers' writes (claims, lease extensions, results) go through
//! one task on one connection: they never compete with each other; a chunk's results, its
//! loop's next claim and whatever claims or extensions are queued meanwhile share one short
//! transaction; before each one the writer lets waiting uploads go first
//! ([`crate::store::WriteGate`]); and the writer, not the uploads, checkpoints the WAL.

use super::queue::{self, Claimed, Outcome};
use super::ComputeError;
use super::WorkerContext;
use crate::analysis::model_fingerprint;
use crate::geometry::Profile;
use crate::store::measurements::{self, ComputeInput};
use crate::store::results::Computed;
use crate::store::Conn;
use crate::store::StoreError;
use std::collections::HashMap;
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, oneshot, watch};
use tokio::task::JoinHandle;

/// Longest a writer transaction waits for uploads to begin theirs: uploads go first, but a
/// steady stream of them must not stop the results.
const MAX_DEFER: Duration = Duration::from_millis(500);
/// Most chunks (of `claim_batch` measurements, 64 by default) committed in one writer
/// transaction; claims and lease extensions queued meanwhile join it. Measured on 2 cores
/// with 1 000-weld uploads: 4 chunks per commit gave no more throughput than 1 (the next
/// claim already rides in each chunk's commit) but held the write lock longer, so uploads
/// waited longer (median 74 ms against 65 ms).
const MAX_CHUNKS_PER_COMMIT: usize = 1;
/// Least time between the writer's WAL checkpoints. Measured with 1 000-weld uploads while
/// the workers run: the checkpoints SQLite otherwise runs inside upload commits cost them
/// 15 % of their throughput (median 57–62 ms against 50–54 ms with the writer's).
const CHECKPOINT_EVERY: Duration = Duration::from_millis(50);

/// A running worker set; [`WorkerHandle::shutdown`] stops it gracefully.
#[derive(Debug)]
pub struct WorkerHandle {
    stop: watch::Sender<bool>,
    loops: Vec<JoinHandle<()>>,
    writer: JoinHandle<()>,
    owner_prefix: String,
    state: WorkerContext,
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
        // The writer ends after the last claim loop (it drains their outcomes first).
        let all = async {
            futures_util::future::join_all(self.loops).await;
            let _ = self.writer.await;
        };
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

/// Starts the claim loops, their writer and the reaper. Two claim loops per compute thread
/// keep the pool busy while another chunk is being written.
pub fn start_workers(context: impl Into<WorkerContext>) -> WorkerHandle {
    let state = &context.into();
    let (stop, stop_rx) = watch::channel(false);
    let owner_prefix = format!("{}-", crate::store::random_hex(6));
    let n_loops = (state.compute.threads() * 2).max(2);
    // Each loop has at most one request outstanding: the channel never holds more.
    let (tx, rx) = mpsc::channel(n_loops);
    let writer = tokio::spawn(writer(state.clone(), rx));
    let writer_tx = Writer(tx);
    let mut loops = Vec::with_capacity(n_loops + 1);
    for i in 0..n_loops {
        let owner = format!("{owner_prefix}{i}");
        loops.push(tokio::spawn(claim_loop(
            state.clone(),
            writer_tx.clone(),
            owner,
            stop_rx.clone(),
        )));
    }
    drop(writer_tx);
    loops.push(tokio::spawn(queue_listener(state.clone(), stop_rx.clone())));
    loops.push(tokio::spawn(reaper(state.clone(), stop_rx)));
    WorkerHandle {
        stop,
        loops,
        writer,
        owner_prefix,
        state: state.clone(),
    }
}

/// PostgreSQL: wakes this instance's idle workers when any instance queues tasks (LISTEN;
/// see [`queue::QueueListener`]), so that a second instance starts on an upload at once
/// rather than at its next poll. Ends at once on SQLite.
async fn queue_listener(state: WorkerContext, mut stop: watch::Receiver<bool>) {
    loop {
        match queue::QueueListener::connect(&state.db).await {
            Ok(None) => return,
            Ok(Some(mut listener)) => loop {
                tokio::select! {
                    r = listener.next() => match r {
                        Ok(()) => state.queue_notify.notify_waiters(),
                        Err(e) => {
                            tracing::warn!(error = %e, "queue notifications lost; listening again");
                            break;
                        }
                    },
                    _ = stop.changed() => return,
                }
            },
            Err(e) => tracing::warn!(error = %e, "cannot listen for queue notifications"),
        }
        tokio::select! {
            _ = tokio::time::sleep(Duration::from_secs(1)) => {}
            _ = stop.changed() => return,
        }
    }
}

async fn reaper(state: WorkerContext, mut stop: watch::Receiver<bool>) {
    let every = Duration::from_secs((state.settings.lease_secs / 2).max(1));
    loop {
        match queue::reap(&state.db, state.settings.max_attempts).await {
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

/// A write of the claim loops, answered once committed (or failed).
enum WriteOp {
    Claim {
        owner: String,
        n: usize,
        lease_secs: u64,
        reply: oneshot::Sender<Result<Vec<Claimed>, String>>,
    },
    Extend {
        owner: String,
        task_ids: Vec<i64>,
        lease_secs: u64,
        reply: oneshot::Sender<Result<(), String>>,
    },
    /// A chunk's outcomes, and the claim of the owner's next chunk (`then_claim` tasks) in
    /// the same commit: one transaction per chunk instead of two.
    Finish {
        owner: String,
        outcomes: Vec<(Claimed, Outcome)>,
        then_claim: Option<(usize, u64)>,
        reply: oneshot::Sender<Result<Vec<Claimed>, String>>,
    },
}

impl WriteOp {
    fn is_finish(&self) -> bool {
        matches!(self, WriteOp::Finish { .. })
    }
}

/// The claim loops' handle on the writer.
#[derive(Clone)]
struct Writer(mpsc::Sender<WriteOp>);

impl Writer {
    async fn call<T>(
        &self,
        op: impl FnOnce(oneshot::Sender<Result<T, String>>) -> WriteOp,
    ) -> Result<T, String> {
        let (reply, answer) = oneshot::channel();
        self.0
            .send(op(reply))
            .await
            .map_err(|_| "the writer has stopped".to_string())?;
        answer
            .await
            .map_err(|_| "the writer has stopped".to_string())?
    }

    async fn claim(&self, owner: &str, n: usize, lease_secs: u64) -> Result<Vec<Claimed>, String> {
        let owner = owner.to_string();
        self.call(|reply| WriteOp::Claim {
            owner,
            n,
            lease_secs,
            reply,
        })
        .await
    }

    async fn extend(&self, owner: &str, task_ids: &[i64], lease_secs: u64) -> Result<(), String> {
        let (owner, task_ids) = (owner.to_string(), task_ids.to_vec());
        self.call(|reply| WriteOp::Extend {
            owner,
            task_ids,
            lease_secs,
            reply,
        })
        .await
    }

    async fn finish(
        &self,
        owner: &str,
        outcomes: Vec<(Claimed, Outcome)>,
        then_claim: Option<(usize, u64)>,
    ) -> Result<Vec<Claimed>, String> {
        let owner = owner.to_string();
        self.call(|reply| WriteOp::Finish {
            owner,
            outcomes,
            then_claim,
            reply,
        })
        .await
    }
}

/// The workers' own connection: like the pool's, but with `synchronous = NORMAL`. Results,
/// claims and leases can always be recomputed or re-taken from the stored measurements, so
/// their commits need not wait for the disk: WAL + NORMAL stays consistent after a power
/// loss and may only lose the latest commits, whose tasks are then still `running` and are
/// recovered at the next start. Uploads (the data nobody can recompute) keep the pool's FULL.
async fn connect(state: &WorkerContext) -> Result<Conn, StoreError> {
    crate::store::queue::connect_worker(&state.db).await
}

/// Commits the claim loops' writes: whatever is queued when a transaction begins goes into
/// it, and every request is answered after the commit. Ends when every loop has gone.
async fn writer(state: WorkerContext, mut rx: mpsc::Receiver<WriteOp>) {
    // SQLite only: on PostgreSQL uploads and results do not exclude each other.
    let gate = state.db.sqlite().map(crate::store::write_gate);
    let mut conn: Option<Conn> = None;
    let mut last_checkpoint = Instant::now();
    while let Some(first) = rx.recv().await {
        // Uploads waiting in `begin_write` go first.
        if let Some(gate) = gate.as_ref().filter(|g| g.waiting() > 0) {
            gate.until_idle(MAX_DEFER).await;
        }
        // Gathered after waiting: what arrived meanwhile joins this commit.
        let mut chunks = usize::from(first.is_finish());
        let mut ops = vec![first];
        while chunks < MAX_CHUNKS_PER_COMMIT {
            match rx.try_recv() {
                Ok(op) => {
                    chunks += usize::from(op.is_finish());
                    ops.push(op);
                }
                Err(_) => break,
            }
        }
        let c = match conn.take() {
            Some(c) => Ok(c),
            None => connect(&state).await,
        };
        let r = match c {
            Ok(mut c) => {
                let turn = match &gate {
                    Some(g) => Some(g.turn().await),
                    None => None,
                };
                let r = commit(&mut c, &ops, state.settings.max_attempts).await;
                drop(turn);
                // A connection that failed may be broken: the next batch opens a new one.
                if r.is_ok() {
                    conn = Some(c);
                } else {
                    let _ = c.close().await;
                }
                r
            }
            Err(e) => Err(e),
        };
        match r {
            Ok(answers) => {
                for (op, a) in ops.into_iter().zip(answers) {
                    answer(op, Ok(a));
                }
            }
            Err(e) => {
                let msg = e.to_string();
                tracing::error!(error = %msg, "worker writes failed");
                for op in ops {
                    answer(op, Err(msg.clone()));
                }
                // Give a locked or failing database a moment before the next attempt.
                tokio::time::sleep(Duration::from_millis(200)).await;
            }
        }
        // Checkpoints here, after the answers, rather than in the commits of uploads (SQLite
        // runs them in whichever commit crosses 1 000 WAL pages): PASSIVE takes no write
        // lock and the turn is free, so uploads commit meanwhile.
        if let Some(c) = conn.as_mut() {
            if last_checkpoint.elapsed() >= CHECKPOINT_EVERY {
                if let Err(e) = crate::store::queue::checkpoint(c).await {
                    tracing::debug!(error = %e, "checkpoint failed");
                }
                last_checkpoint = Instant::now();
            }
        }
    }
    if let Some(c) = conn {
        let _ = c.close().await;
    }
}

/// What one request got from a commit: the tasks it claimed (none for an extension).
type Answer = Vec<Claimed>;

/// Runs `ops` in one transaction: every chunk's outcomes together, then the claims and
/// lease extensions.
async fn commit(
    conn: &mut Conn,
    ops: &[WriteOp],
    max_attempts: u32,
) -> Result<Vec<Answer>, StoreError> {
    let mut tx = conn.begin().await?;
    let chunks: Vec<(&str, &[(Claimed, Outcome)])> = ops
        .iter()
        .filter_map(|op| match op {
            WriteOp::Finish {
                owner, outcomes, ..
            } => Some((owner.as_str(), outcomes.as_slice())),
            _ => None,
        })
        .collect();
    if !chunks.is_empty() {
        queue::finish_in_tx(&mut tx, &chunks, max_attempts).await?;
    }
    let mut answers = Vec::with_capacity(ops.len());
    for op in ops {
        let claimed = match op {
            WriteOp::Claim {
                owner,
                n,
                lease_secs,
                ..
            }
            | WriteOp::Finish {
                owner,
                then_claim: Some((n, lease_secs)),
                ..
            } => queue::claim_on(&mut tx, owner, *n, *lease_secs).await?,
            WriteOp::Extend {
                owner,
                task_ids,
                lease_secs,
                ..
            } => {
                queue::extend(&mut tx, owner, task_ids, *lease_secs).await?;
                Vec::new()
            }
            WriteOp::Finish {
                then_claim: None, ..
            } => Vec::new(),
        };
        answers.push(claimed);
    }
    tx.commit().await?;
    Ok(answers)
}

fn answer(op: WriteOp, a: Result<Answer, String>) {
    // A loop that has gone (shutdown) no longer listens: nothing to do.
    match op {
        WriteOp::Claim { reply, .. } | WriteOp::Finish { reply, .. } => {
            let _ = reply.send(a);
        }
        WriteOp::Extend { reply, .. } => {
            let _ = reply.send(a.map(|_| ()));
        }
    }
}

async fn claim_loop(
    state: WorkerContext,
    writer: Writer,
    owner: String,
    mut stop: watch::Receiver<bool>,
) {
    let cfg = state.settings.clone();
    // Tasks claimed with the previous chunk's commit.
    let mut in_hand: Vec<Claimed> = Vec::new();
    loop {
        if in_hand.is_empty() {
            if *stop.borrow() {
                return;
            }
            // Registered before claiming, so a notification between an empty claim and the wait is not lost.
            let notified = state.queue_notify.notified();
            tokio::pin!(notified);
            notified.as_mut().enable();
            match writer.claim(&owner, cfg.claim_batch, cfg.lease_secs).await {
                Ok(tasks) if tasks.is_empty() => {
                    tokio::select! {
                        _ = &mut notified => {}
                        _ = tokio::time::sleep(Duration::from_millis(500)) => {}
                        _ = stop.changed() => return,
                    }
                    continue;
                }
                Ok(tasks) => in_hand = tasks,
                Err(e) => {
                    tracing::error!(error = %e, "claiming failed");
                    tokio::select! {
                        _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                        _ = stop.changed() => return,
                    }
                    continue;
                }
            }
        }
        let tasks = std::mem::take(&mut in_hand);
        // Once stopping, the chunk in hand is finished but nothing more is claimed.
        let then_claim = (!*stop.borrow()).then_some((cfg.claim_batch, cfg.lease_secs));
        match process(&state, &writer, &owner, tasks, then_claim).await {
            Ok(next) => in_hand = next,
            Err(e) => {
                // The leases run out and the reaper re-queues the tasks.
                tracing::error!(error = %e, owner, "finishing a chunk failed");
                tokio::time::sleep(Duration::from_millis(200)).await;
            }
        }
    }
}

/// Nice value of the compute threads while they run background computations.
const BACKGROUND_NICE: i32 = 10;

/// Lowers the CPU priority of the calling compute thread, once: requests (uploads parse and
/// validate on other threads) then win the cores from the background computation when both
/// want them, which otherwise doubled the median upload latency on 2 cores. Nothing is lost
/// when the machine is otherwise idle: a nice thread still gets every free cycle.
fn background_priority() {
    thread_local!(static DONE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) });
    // Only the pool's own threads: when the pool could not be built, work runs on tokio's
    // blocking threads, which also parse uploads.
    let ours = std::thread::current()
        .name()
        .is_some_and(|n| n.starts_with("weldforce-compute"));
    if !ours || DONE.with(|d| d.replace(true)) {
        return;
    }
    #[cfg(target_os = "linux")]
    // SAFETY: gettid and setpriority take plain integers and touch no memory of ours; on
    // Linux a thread id names that thread alone, so only this thread's priority changes.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        if libc::setpriority(libc::PRIO_PROCESS, tid, BACKGROUND_NICE) != 0 {
            tracing::debug!("could not lower the priority of a compute thread");
        }
    }
}

/// Computes one measurement: the configured speeds plus the section's line speed, with the
/// section's contact law, and the fingerprint of the model that computed it.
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
        spacing: None,
    };
    // The section's contact choice over the service's default: the effective configuration,
    // whose fingerprint is the one `app::staleness` expects for the section.
    let config = compute.config_for(input.contact_model);
    let r = compute
        .analyze_with(&input.params, &config, &profile, &speeds)
        .map(|analysis| Computed {
            measurement_id: input.measurement_id.clone(),
            line_speed_kmh: input.line_speed_kmh,
            analysis,
            // The parameters and settings this very computation used: if the section changed
            // since they were read, a newer task supersedes this one and its results are not
            // written (`queue::finish_in_tx`), so the stored fingerprint is always true.
            model_fingerprint: Some(model_fingerprint(&input.params, &config)),
        });
    (r, start.elapsed().as_secs_f64())
}

/// Loads, computes and finishes one chunk; returns the next chunk, claimed in the same
/// commit when `then_claim` asks for it.
async fn process(
    state: &WorkerContext,
    writer: &Writer,
    owner: &str,
    tasks: Vec<Claimed>,
    then_claim: Option<(usize, u64)>,
) -> Result<Vec<Claimed>, String> {
    let cfg = &state.settings;
    let ids: Vec<String> = tasks.iter().map(|t| t.measurement_id.clone()).collect();
    let loaded = measurements::load_for_compute(&state.db, &ids)
        .await
        .map_err(|e| e.to_string())?;
    let mut load_errors: HashMap<String, String> = HashMap::new();
    let mut ok_inputs: Vec<ComputeInput> = Vec::with_capacity(loaded.len());
    for r in loaded {
        match r {
            Ok(i) => ok_inputs.push(i),
            Err((id, e)) => {
                load_errors.insert(id, e.to_string());
            }
        }
    }
    let speeds = cfg.speeds_kmh.clone();
    let work = state.compute.run(move |c| {
        background_priority();
        let out = c.par_map(&ok_inputs, |i| compute_one(c, &speeds, i));
        ok_inputs
            .into_iter()
            .map(|i| i.measurement_id)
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
                if let Err(e) = writer.extend(owner, &task_ids, cfg.lease_secs).await {
                    tracing::warn!(error = %e, "extending leases failed");
                }
            }
        }
    };
    let mut by_id: HashMap<String, Result<Computed, String>> = HashMap::new();
    match computed {
        Ok(list) => {
            for (id, (r, secs)) in list {
                (state.on_computed)(secs, r.is_ok());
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
                load_errors.get(&t.measurement_id),
            ) {
                (Some(Ok(c)), _) => Outcome::Done(c),
                (Some(Err(e)), _) => Outcome::Failed(e),
                (None, Some(e)) => Outcome::Failed(e.clone()),
                (None, None) => Outcome::Failed("the measurement is not stored".to_string()),
            };
            (t, outcome)
        })
        .collect();
    // The leases are kept alive until the commit: the writer may be letting uploads go
    // first. Extended on the pool: the writer is busy with this very request.
    let finish = writer.finish(owner, outcomes, then_claim);
    tokio::pin!(finish);
    loop {
        tokio::select! {
            r = &mut finish => return r,
            _ = tick.tick() => {
                if let Err(e) = queue::extend(&state.db, owner, &task_ids, cfg.lease_secs).await {
                    tracing::warn!(error = %e, "extending leases failed");
                }
            }
        }
    }
}
