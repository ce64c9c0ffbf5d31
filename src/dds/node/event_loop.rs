//! The DDS thread's event loop (mio): on each pass it makes the endpoints of vehicles spawned
//! (or drops those deleted), publishes what the loop queued, takes each due vehicle's commands,
//! serves the due services in a fixed order (`~/reset`, each `/<name>/reset`, `~/step`, the
//! parameter services, the Simulation Interfaces services), sends the loop's replies (and
//! those that waited for their client's reply reader), and waits for the next reader to become readable.

use std::sync::atomic::{AtomicBool, Ordering};

use crate::config::ClockMode;
use crate::dds::link::{DdsEnd, Reply};
use crate::engine::VehicleCommand;
use crate::ros::params::ParamStore;

use super::action::ActionService;
use super::calls::{Calls, Route};
use super::drain::drain;
use super::entities::{Entities, Grow, WireCommand};
use super::families::{Params, ResetService, StepService};
use super::frames::FramePublisher;
use super::ready::{action_token, param_token, sim_token, Readiness, RESET, STEP};
use super::report::DdsReport;

/// Serves until `stop` is set (and the loop's last frames are published); returns what it did.
pub(super) fn serve(
    e: &mut Entities,
    grow: &mut Grow<'_>,
    mut poll: mio::Poll,
    link: &DdsEnd,
    stop: &AtomicBool,
    mut store: ParamStore,
) -> DdsReport {
    let mut r = DdsReport::default();
    let mut events = mio::Events::with_capacity(32);
    let mut ready = Readiness::new();
    let mut calls = Calls::default();
    let frames = FramePublisher {
        wall_stamps: store.config().clock == ClockMode::Realtime,
    };
    loop {
        let stopping = stop.load(Ordering::Relaxed);
        // Replies first, then the queue: whatever the loop queued before a reply (the last
        // pose of a step) goes out before the reply does.
        let mut replies: Vec<Reply> = link.replies.try_iter().collect();
        // A spawned vehicle's endpoints exist before its first state goes out.
        grow_with(&replies, e, grow, poll.registry());
        frames.publish_queued(e, link, &mut r);
        if stopping {
            return r;
        }
        // Only the readers that poll said are readable (or that were left with samples), and
        // all of them on a sweep: each take on a reader costs even when it has nothing.
        take_commands(e, link, &mut ready, &mut r);
        take_requests(e, link, &mut store, &mut calls, &mut ready, &mut r);
        e.action.take_replies(&mut replies, link, &mut r);
        calls.answer(e, replies, &mut r);
        calls.flush(e, &mut r);
        // Wakes when a command or request arrives (so it reaches the loop before its next
        // tick) and when the loop has queued a tick's messages.
        ready.wait(&mut poll, &mut events);
    }
}

/// Makes (or drops) the endpoints of each vehicle that `replies` spawn (or delete).
fn grow_with(replies: &[Reply], e: &mut Entities, grow: &mut Grow<'_>, r: &mio::Registry) {
    for reply in replies {
        if let Reply::Sim {
            change: Some(c), ..
        } = reply
        {
            if let Err(err) = grow.apply(e, c, r) {
                log::error!("the endpoints of {c:?} could not be made: {err}");
            }
        }
    }
}

/// Takes the commands of every vehicle whose `cmd` reader is due and queues them for the loop;
/// counts those that failed to decode (the session counts them as rejected, and warns).
fn take_commands(e: &Entities, link: &DdsEnd, ready: &mut Readiness, r: &mut DdsReport) {
    let (mut received, mut undecodable) = (0, 0);
    for (v, ve) in e.vehicles.iter().enumerate() {
        let Some(ve) = ve else { continue };
        let (token, _) = e.vehicle_tokens(v);
        if !ready.due(token) {
            continue;
        }
        let bounded = drain(
            || ve.cmd.take(),
            |taken| match taken {
                Ok((WireCommand(msg), _info)) => {
                    received += 1;
                    link.commands.push(VehicleCommand { vehicle: v, msg });
                }
                Err(_) => undecodable += 1,
            },
        );
        ready.more(token, bounded);
    }
    r.commands_received += received;
    r.command_errors += undecodable;
    link.undecodable.fetch_add(undecodable, Ordering::Relaxed);
}

/// Serves every due service, in order: `~/reset`, each vehicle's `/<name>/reset`, `~/step`,
/// the parameter services, the Simulation Interfaces services, the action's.
fn take_requests(
    e: &mut Entities,
    link: &DdsEnd,
    store: &mut ParamStore,
    calls: &mut Calls,
    ready: &mut Readiness,
    r: &mut DdsReport,
) {
    let vehicle_resets = e.vehicles.iter().enumerate().filter_map(|(v, ve)| {
        let server = ve.as_ref()?.reset.as_ref()?;
        Some((Some(v), server, e.vehicle_tokens(v).1))
    });
    for (vehicle, server, token) in [(None, &e.reset, RESET)].into_iter().chain(vehicle_resets) {
        if ready.due(token) {
            let mut reset = ResetService { vehicle };
            let bounded = calls.serve(&mut reset, server, Route::Reset(vehicle), link, r);
            ready.more(token, bounded);
        }
    }
    if ready.due(STEP) {
        let bounded = calls.serve(&mut StepService, &e.step, Route::Step, link, r);
        ready.more(STEP, bounded);
    }
    for (i, (service, server)) in e.params.iter().enumerate() {
        let token = param_token(i);
        if ready.due(token) {
            let mut params = Params {
                service: *service,
                store,
            };
            let bounded = calls.serve(&mut params, server, Route::Param(i), link, r);
            ready.more(token, bounded);
        }
    }
    for (i, (service, server)) in e.sim.iter().enumerate() {
        let token = sim_token(e.params.len(), i);
        if ready.due(token) {
            let bounded = calls.serve(&mut { *service }, server, Route::Sim(i), link, r);
            ready.more(token, bounded);
        }
    }
    for (i, service) in ActionService::ALL.into_iter().enumerate() {
        let token = action_token(e.params.len(), e.sim.len(), i);
        if ready.due(token) {
            let bounded = e.action.serve(service, link, r);
            ready.more(token, bounded);
        }
    }
}
