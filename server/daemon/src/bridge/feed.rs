//! The publisher thread's end of the bridge: each tick's snapshot becomes
//! the bridge's payloads (every tick's contact sample and joint sample, a displacement frame
//! at `zenoh_frame_hz`, the state on each change), offered to a bounded
//! queue that the bridge thread drains. A full queue drops the payload and
//! counts it: neither the simulation nor the other transports ever wait
//! for the network beyond this host.

use crate::shared::Snapshot;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::SyncSender;
use std::sync::Arc;
use vesselsim_proto::bridge::{
    encode_contact, encode_displacements, encode_joints, encode_wrench_stamped, WRENCH_FRAME,
};
use vesselsim_proto::messages::ServerState;
use vesselsim_proto::shm::{ShmContact, ShmFrameHeader};

/// What the bridge thread puts on the network.
#[derive(Debug)]
pub enum Outbound {
    Displacements(Vec<u8>),
    Contact(Vec<u8>),
    /// The instruments' joint sample, in scenes that have instruments.
    Joints(Vec<u8>),
    /// The contact force as ROS 2's `WrenchStamped` (CDR).
    Wrench(Vec<u8>),
    /// The state report, JSON.
    State(String),
    /// The model's latest error estimate, JSON, once a second.
    Estimate(String),
    /// A refused command, JSON (from the command subscriber).
    Refusal(String),
    /// The publisher has stopped: put what is queued and close.
    Stop,
}

pub struct BridgeFeed {
    /// A displacement frame every this many ticks.
    every: u64,
    tx: SyncSender<Outbound>,
    /// Payloads dropped on a full queue.
    pub lost: Arc<AtomicU64>,
    last_state: Option<ServerState>,
}

impl BridgeFeed {
    pub fn new(tx: SyncSender<Outbound>, rate_hz: f64, frame_hz: f64) -> BridgeFeed {
        BridgeFeed {
            every: (rate_hz / frame_hz).round().max(1.0) as u64,
            tx,
            lost: Arc::default(),
            last_state: None,
        }
    }

    /// Whether `item` was queued.
    fn send(&self, item: Outbound) -> bool {
        let queued = self.tx.try_send(item).is_ok();
        if !queued {
            self.lost.fetch_add(1, Ordering::Relaxed);
        }
        queued
    }

    /// Takes the tick's snapshot.
    pub fn offer(&mut self, snap: &Snapshot) {
        // A fault is reported at every tick that has one (each is a new
        // divergence caught), other states on change: as TCP does.
        // A change is taken as told only once it is queued: one dropped on
        // a full queue is offered again next tick, or subscribers (and the
        // `state` queryable) would keep the old state until the next change.
        if (self.last_state != Some(snap.state) || snap.fault.is_some())
            && self.send(Outbound::State(state_json(snap)))
        {
            self.last_state = Some(snap.state);
        }
        let c = &snap.contact;
        let _ = self.send(Outbound::Contact(encode_contact(&ShmContact::from(c))));
        let _ = self.send(Outbound::Wrench(encode_wrench_stamped(
            c.step_end_unix_ns,
            WRENCH_FRAME,
            c.force_n,
            c.torque_nm,
        )));
        if !snap.joints.instruments.is_empty() {
            let _ = self.send(Outbound::Joints(encode_joints(&snap.joints)));
        }
        if let Some(s) = &snap.stats {
            if let Ok(json) = serde_json::to_string(&s.error_estimate) {
                let _ = self.send(Outbound::Estimate(json));
            }
        }
        if snap.tick.is_multiple_of(self.every) {
            let header = ShmFrameHeader {
                tick: snap.tick,
                sim_time_s: snap.sim_time_s,
                step_end_unix_ns: snap.step_end_unix_ns,
                commands_applied: snap.commands_applied,
                state: snap.state as u32,
                node_count: snap.displacements.len() as u32,
            };
            let _ = self.send(Outbound::Displacements(encode_displacements(
                &header,
                &snap.displacements,
            )));
        }
    }
}

impl Drop for BridgeFeed {
    /// The command subscriber holds a sender too, so the queue does not
    /// close when this end goes: the bridge is told. Waits for room (the
    /// bridge thread is draining), so the stop is never lost.
    fn drop(&mut self) {
        let _ = self.tx.send(Outbound::Stop);
    }
}

/// The state as the `state` key carries it.
pub fn state_json(snap: &Snapshot) -> String {
    serde_json::json!({
        "state": format!("{:?}", snap.state).to_lowercase(),
        "tick": snap.tick,
        "sim_time_s": snap.sim_time_s,
        "reason": snap.fault.map(|f| f.to_string()).unwrap_or_default(),
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc::sync_channel;

    #[test]
    fn a_state_change_dropped_on_a_full_queue_is_offered_again() {
        // Room for one payload: a tick's state fills it, and the next
        // tick's change finds it full.
        let (tx, rx) = sync_channel(1);
        let mut feed = BridgeFeed::new(tx, 1000.0, 1.0);
        let shared = crate::shared::Shared::new(4, 0, &[], 1, 1);
        let mut snap = shared.free.pop().expect("one snapshot");
        snap.state = ServerState::Enabled;
        feed.offer(&snap);
        snap.tick = 1;
        snap.state = ServerState::Paused;
        feed.offer(&snap);
        let told: Vec<String> = rx
            .try_iter()
            .map(|o| match o {
                Outbound::State(s) => s,
                other => panic!("{other:?} queued before the state"),
            })
            .collect();
        assert_eq!(told.len(), 1);
        assert!(told[0].contains("\"enabled\""), "{told:?}");
        assert!(feed.lost.load(Ordering::Relaxed) > 0);
        // The queue has room again: the change that was lost is told.
        snap.tick = 2;
        feed.offer(&snap);
        match rx.try_recv() {
            Ok(Outbound::State(s)) => assert!(s.contains("\"paused\""), "{s}"),
            other => panic!("the paused state was not told again: {other:?}"),
        }
        // The queue is empty: the feed's stop, sent when dropped, fits.
        drop(feed);
        assert!(matches!(rx.try_recv(), Ok(Outbound::Stop)));
    }
}
