//! Each attack of [`super::hostile`] against a server of this process on
//! loopback, while a real client is served: it must get every row fed,
//! in order, and be getting them during the attack; a new client must
//! get in at any moment of it; and the server must count what it did to
//! the attacker, by why. (The server's memory is measured in a process of
//! its own: `bench foxglove` in tests/tests/viewers.rs.)

use std::net::{Ipv4Addr, SocketAddr};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use flexjoint_recording::row::parts;
use flexjoint_recording::{Meta, Row};
use tungstenite::Message;

use super::hostile::{self, Outcome};
use super::*;

fn row(seq: u64) -> Row {
    let mut r = Row::new(seq);
    r.parts = parts::SAMPLE | parts::STATE | parts::TORQUE | parts::ANSWERED;
    r.t_sample_ns = 1_000_000 * (seq + 1);
    r
}

/// A real client, subscribed to plant-state, reading every frame: the
/// seqs it got, in order, and how many so far.
struct RealClient {
    addr: String,
    got: Arc<AtomicU64>,
    reader: JoinHandle<Vec<u64>>,
}

impl RealClient {
    fn join(addr: SocketAddr) -> Self {
        let mut ws = hostile::connect(addr, Duration::from_secs(5)).unwrap();
        let mine = ws.get_ref().local_addr().unwrap().to_string();
        let _ = ws.get_ref().set_read_timeout(Some(Duration::from_secs(10)));
        let channel = loop {
            if let Message::Text(t) = ws.read().unwrap() {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                if v["op"] == "advertise" {
                    let chans = v["channels"].as_array().unwrap();
                    let ps = chans
                        .iter()
                        .find(|c| c["topic"] == crate::topics::PLANT_STATE)
                        .unwrap();
                    break ps["id"].as_u64().unwrap();
                }
            }
        };
        let sub = serde_json::json!({"op": "subscribe",
            "subscriptions": [{"id": 1, "channelId": channel}]});
        ws.send(Message::Text(sub.to_string().into())).unwrap();
        let got = Arc::new(AtomicU64::new(0));
        let g = got.clone();
        let reader = std::thread::spawn(move || {
            let mut seqs = Vec::new();
            while let Ok(m) = ws.read() {
                if let Message::Binary(f) = m {
                    let v: serde_json::Value = serde_json::from_slice(&f[13..]).unwrap();
                    seqs.push(v["seq"].as_u64().unwrap());
                    g.fetch_add(1, Ordering::Release);
                }
            }
            seqs
        });
        Self {
            addr: mine,
            got,
            reader,
        }
    }
}

/// Rows at about 1 kHz into the server, a batch each 10, until told to stop.
struct Feeder {
    fed: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    thread: JoinHandle<LiveServer>,
}

impl Feeder {
    fn start(mut server: LiveServer) -> Self {
        let (fed, stop) = (
            Arc::new(AtomicU64::new(0)),
            Arc::new(AtomicBool::new(false)),
        );
        let (f, s) = (fed.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            let mut seq = 0;
            while !s.load(Ordering::Acquire) {
                server.row(&row(seq));
                seq += 1;
                if seq.is_multiple_of(10) {
                    server.end_batch();
                    f.store(seq, Ordering::Release);
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            server
        });
        Self { fed, stop, thread }
    }
}

/// What an attack came to, beside the real client.
struct Attacked<T> {
    outcome: T,
    served: LiveServed,
    /// Probes of a new client during the attack, each Ok or why not.
    probes: Vec<Result<Duration, String>>,
}

/// Runs `attack` against a server that serves a real client and is
/// probed by new ones every 250 ms while it lasts (a second at least);
/// checks the real client got every row fed, in order, and got rows
/// during that window.
fn under_attack<T: Send + 'static>(
    attack: impl FnOnce(SocketAddr) -> T + Send + 'static,
) -> Attacked<T> {
    let meta = Meta::new("hostile test", "flexjoint-live-test", 1000.0);
    let server = LiveServer::start("127.0.0.1", 0, 1 << 16, &meta, Facts::of(&meta, None)).unwrap();
    let addr = SocketAddr::from((Ipv4Addr::LOCALHOST, server.port()));
    let real = RealClient::join(addr);
    // Its subscription reaches the server before the first row.
    std::thread::sleep(Duration::from_millis(200));
    let feeder = Feeder::start(server);
    std::thread::sleep(Duration::from_millis(300));
    let fed_before = feeder.fed.load(Ordering::Acquire);
    let attacking = Arc::new(AtomicBool::new(true));
    let a = attacking.clone();
    let prober = std::thread::spawn(move || {
        let mut probes = Vec::new();
        while a.load(Ordering::Acquire) {
            probes.push(hostile::probe(addr, Duration::from_secs(3)));
            std::thread::sleep(Duration::from_millis(250));
        }
        probes
    });
    let began = Instant::now();
    let outcome = std::thread::spawn(move || attack(addr)).join().unwrap();
    // A short attack (a message, a few hundred) is over in milliseconds:
    // the window looked at is a second at least.
    std::thread::sleep(Duration::from_secs(1).saturating_sub(began.elapsed()));
    attacking.store(false, Ordering::Release);
    let got_during = real.got.load(Ordering::Acquire);
    let probes = prober.join().unwrap();
    feeder.stop.store(true, Ordering::Release);
    let server = feeder.thread.join().unwrap();
    let fed = feeder.fed.load(Ordering::Acquire);
    let waiting = Instant::now();
    while real.got.load(Ordering::Acquire) < fed && waiting.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let served = server.stop();
    let seqs = real.reader.join().unwrap();
    let real_addr = real.addr;
    assert!(
        seqs.len() as u64 >= fed,
        "the real client got {} of {fed} rows fed",
        seqs.len()
    );
    assert!(
        seqs.iter().enumerate().all(|(i, s)| *s == i as u64),
        "the real client's rows are not 0, 1, 2, ...: {:?}",
        seqs.windows(2).find(|w| w[1] != w[0] + 1)
    );
    assert!(
        got_during > fed_before,
        "the real client got {got_during} rows by the attack's end, no more than the {fed_before} fed before it"
    );
    let real_served = served
        .clients
        .iter()
        .find(|c| c.addr == real_addr)
        .expect("the real client among those served");
    assert_eq!(
        (real_served.dropped, real_served.cut_off),
        (0, None),
        "{real_served:?}"
    );
    Attacked {
        outcome,
        served,
        probes,
    }
}

fn all_got_in(probes: &[Result<Duration, String>]) {
    assert!(!probes.is_empty());
    let refused: Vec<_> = probes.iter().filter_map(|p| p.as_ref().err()).collect();
    assert!(
        refused.is_empty(),
        "new clients kept out: {refused:?} of {}",
        probes.len()
    );
}

#[test]
fn sixty_four_silent_connections_renewed_as_they_are_closed_keep_no_client_out() {
    let a = under_attack(|addr| hostile::silent(addr, MAX_HANDSHAKES, 3 * HANDSHAKE).unwrap());
    all_got_in(&a.probes);
    let o: Outcome = a.outcome;
    // Each was closed at least once: crowded out by a probe, or late.
    assert!(o.closed_by_server >= MAX_HANDSHAKES as u64, "{o:?}");
    let t = a.served.turned_away;
    assert!(t.late + t.crowded_out >= MAX_HANDSHAKES as u64, "{t:?}");
}

/// A probe whose request is there by its accept is done at once and
/// crowds out no one; one more silent connection than the door holds
/// must.
#[test]
fn one_connection_more_than_the_door_holds_crowds_out_the_oldest() {
    let a = under_attack(|addr| hostile::silent(addr, MAX_HANDSHAKES + 1, HANDSHAKE / 2).unwrap());
    all_got_in(&a.probes);
    let t = a.served.turned_away;
    assert!(a.outcome.closed_by_server >= 1, "{:?}", a.outcome);
    assert!(t.crowded_out >= 1 && t.late == 0, "{t:?}");
}

#[test]
fn a_handshake_dripped_a_byte_each_100_ms_is_cut_at_its_deadline_not_kept_by_each_byte() {
    let a = under_attack(|addr| {
        hostile::drip(addr, Duration::from_millis(100), 2 * HANDSHAKE).unwrap()
    });
    all_got_in(&a.probes);
    // Closed within the attack's 4 s: each byte would restart a per-read
    // timeout, and tungstenite's own check of small packets would end it
    // only after 65 of them (6.5 s).
    let o = a.outcome;
    assert!(o.closed_by_server >= 1, "{o:?}");
    assert!(a.served.turned_away.late >= 1, "{:?}", a.served.turned_away);
}

#[test]
fn a_60_mib_message_in_4_mib_frames_is_cut_off_at_its_first_frame_header() {
    let a = under_attack(|addr| hostile::oversized(addr, 60 << 20, 4 << 20).unwrap());
    all_got_in(&a.probes);
    let o = a.outcome;
    assert!(o.closed_by_server == 1 && o.messages == 0, "{o:?}");
    assert!(o.bytes_sent < 60 << 20, "{o:?}");
    assert_eq!(a.served.cut_off.oversized, 1, "{:?}", a.served.cut_off);
    let cut = a
        .served
        .clients
        .iter()
        .find(|c| c.cut_off.is_some())
        .unwrap();
    assert_eq!(cut.cut_off, Some(CutOff::Oversized));
}

#[test]
fn ten_thousand_subscribes_are_cut_off_past_the_burst_and_cost_one_subscription() {
    let a = under_attack(|addr| hostile::subscribes(addr, 10_000).unwrap());
    all_got_in(&a.probes);
    let o = a.outcome;
    assert_eq!(o.closed_by_server, 1, "{o:?}");
    assert_eq!(a.served.cut_off.flooding, 1, "{:?}", a.served.cut_off);
    let cut = a
        .served
        .clients
        .iter()
        .find(|c| c.cut_off.is_some())
        .unwrap();
    assert_eq!(cut.cut_off, Some(CutOff::Flooding));
    // One subscription of one channel (the others were refused): it was
    // offered what it subscribed to, once, not once a subscribe.
    assert!(cut.offered <= a.served.counts.rows, "{cut:?}");
    if let Some(why) = &o.close_reason {
        assert!(why.contains("a second"), "{why}");
    }
}

#[test]
fn text_that_is_not_of_the_protocol_is_answered_then_cut_off() {
    let a = under_attack(|addr| hostile::garbage(addr, 100).unwrap());
    all_got_in(&a.probes);
    assert_eq!(a.served.cut_off.garbage, 1, "{:?}", a.served.cut_off);
    if let Some(why) = &a.outcome.close_reason {
        assert!(why.contains("not of the protocol"), "{why}");
    }
}

#[test]
fn a_connect_and_leave_storm_keeps_no_client_out_and_keeps_a_bounded_list() {
    let a = under_attack(|addr| hostile::storm(addr, 1000.0, Duration::from_secs(2)).unwrap());
    all_got_in(&a.probes);
    let o = a.outcome;
    assert!(o.connections > 100, "{o:?}");
    let s = &a.served;
    // The real client, the probes and the storm's whole handshakes.
    assert!(s.clients_total > o.messages, "{} of {o:?}", s.clients_total);
    assert!(s.clients.len() <= LEFT_KEPT, "{}", s.clients.len());
    assert!(s.turned_away.abandoned > 0, "{:?}", s.turned_away);
}
