//! `bench clean`: removes what dead iceoryx2 nodes left behind on a prefix.
//!
//! A process killed with SIGKILL leaves its iceoryx2 node behind: the node's
//! files, its ports registered in every service it had opened, and those
//! services themselves when nobody else holds them. iceoryx2 0.10 removes
//! every dead node of the user whenever any node of that user is created or
//! dropped (its default config), so the remains last until the next
//! iceoryx2 process starts or ends; the loop processes also clean up at
//! start-up (`common::channel::node`). This command does it by hand, without
//! creating a node of its own, and says what it found, one line per item:
//!
//! - `removed  dead node …`: a dead node registered in a `<prefix>/…`
//!   service, with the services it was in; iceoryx2's
//!   `DeadNodeView::try_remove_stale_resources` removes it from all of its
//!   services, then its own files (its services, not only the prefix's: a
//!   dead node is cleaned whole or not at all);
//! - `removed  service …`: a `<prefix>/…` service that disappeared with its
//!   last (dead) node;
//! - `left     service …`: a service still used by a live node, one line per
//!   live node with its owner's pid and executable as iceoryx2 records them;
//! - `left     node …` when iceoryx2 cannot tell (no permission to read its
//!   state: another user's node) or finds it inconsistent.
//!
//! `--dry-run` prints the same lines with `would remove` and removes nothing.
//!
//! **Why `--prefix` is exact and `--all` exists.** iceoryx2 0.10 records in
//! each service's dynamic config the nodes registered in it, and
//! `Service::list` gives each service with the state (alive, dead,
//! inaccessible) of those nodes: so a dead node *is* attributed to the
//! prefix's services cleanly, and nothing outside the prefix is touched
//! except the other services of a node that is dead anyway. What the
//! service view cannot reach is a dead node that is in no service at all (a
//! process killed between creating its node and opening its first service,
//! or whose services another cleanup already took apart): its node record
//! (`Node::list`) carries a pid, an executable and a node name, but no
//! service names, so nothing ties it to a prefix. Those are listed as `left`
//! and `--all` removes them, and every other dead node on the machine
//! whatever its prefix: they are dead, so no live process loses anything.
//!
//! Exit codes: 0 when done, 2 for a prefix that gives no valid service name,
//! 1 when iceoryx2 cannot list its services or nodes or a removal fails.

use std::collections::BTreeMap;

use common::census::{self, DeadNode, NodeSeen, NotRemoved, ServiceSeen};
use common::channel::{self, ServiceNames};

use crate::Failure;

#[derive(clap::Args)]
pub struct CleanArgs {
    /// Prefix of the services to clean (`<prefix>/sensor`, ...).
    #[arg(long, default_value = channel::DEFAULT_PREFIX)]
    pub prefix: String,
    /// List what would be removed; remove nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Also remove every other dead iceoryx2 node on the machine, those in no
    /// service of the prefix included.
    #[arg(long)]
    pub all: bool,
}

/// Dead nodes removed (or, on a dry run, that would be), one line each.
struct Removal {
    dry_run: bool,
    removed: usize,
    failures: Vec<String>,
}

impl Removal {
    fn verb(&self) -> &'static str {
        if self.dry_run {
            "would remove"
        } else {
            "removed "
        }
    }

    /// Removes one dead node (`what` says which) and reports it.
    fn remove(&mut self, node: DeadNode, what: &str) {
        let outcome = if self.dry_run { Ok(()) } else { node.remove() };
        match outcome {
            Ok(()) => {
                println!("{} {what}", self.verb());
                self.removed += 1;
            }
            Err(e @ NotRemoved::AlreadyGone) => println!("left     {what}: {e}"),
            Err(e) => {
                println!("failed   {what}: {e}");
                self.failures.push(e.to_string());
            }
        }
    }
}

/// The dead nodes of `services`, each once, with the services it was in.
fn dead_nodes_of(services: &[ServiceSeen]) -> BTreeMap<u128, (DeadNode, Vec<String>)> {
    let mut dead: BTreeMap<u128, (DeadNode, Vec<String>)> = BTreeMap::new();
    for s in services {
        for n in &s.nodes {
            if let NodeSeen::Dead(d) = n {
                dead.entry(d.id())
                    .or_insert_with(|| ((**d).clone(), Vec::new()))
                    .1
                    .push(s.name.clone());
            }
        }
    }
    dead
}

/// What is left of the prefix after the removal (a dry run removed
/// nothing: a service would go with its nodes when every node in it is dead).
fn what_is_left(args: &CleanArgs, before: &[ServiceSeen]) -> Result<Vec<ServiceSeen>, Failure> {
    if !args.dry_run {
        return Ok(census::services_under(&args.prefix)?);
    }
    Ok(before
        .iter()
        .filter(|s| s.nodes.is_empty() || !s.nodes.iter().all(NodeSeen::is_dead))
        .map(|s| ServiceSeen {
            nodes: s.nodes.iter().filter(|n| !n.is_dead()).cloned().collect(),
            ..s.clone()
        })
        .collect())
}

/// Prints the services that went with their last node; returns how many.
fn report_removed_services(before: &[ServiceSeen], after: &[ServiceSeen], verb: &str) -> usize {
    let mut removed = 0;
    for s in before {
        if !after
            .iter()
            .any(|a| a.name == s.name && a.pattern == s.pattern)
        {
            println!(
                "{verb} service {} ({}): its last node was dead",
                s.name, s.pattern
            );
            removed += 1;
        }
    }
    removed
}

/// Prints what is left and who holds it; returns the services in use by live nodes.
fn report_left(after: &[ServiceSeen]) -> usize {
    let mut live_services = 0usize;
    for s in after {
        let service = format!("service {} ({})", s.name, s.pattern);
        if s.nodes.is_empty() {
            println!(
                "left     {service}: no node registered in it (not a dead node's: left alone)"
            );
        }
        let mut live = false;
        for n in &s.nodes {
            match n {
                NodeSeen::Alive { who } => {
                    live = true;
                    println!("left     {service}: in use by live node {who}");
                }
                NodeSeen::Dead(d) => println!(
                    "left     {service}: dead node {} still registered",
                    d.who()
                ),
                NodeSeen::Inaccessible { id } => println!(
                    "left     {service}: node {id} is not accessible to this user (another user's?)"
                ),
                NodeSeen::Undefined { id } => println!(
                    "left     {service}: node {id} is in an undefined state (iceoryx2 cannot judge it)"
                ),
            }
        }
        live_services += usize::from(live);
    }

    live_services
}

/// Dead nodes the prefix's services do not show: removed with `--all`,
/// else listed; returns how many were left.
fn dead_elsewhere(
    args: &CleanArgs,
    seen: &[u128],
    removal: &mut Removal,
) -> Result<usize, Failure> {
    let prefix = &args.prefix;
    let mut others = 0usize;
    for node in census::dead_nodes()? {
        if seen.contains(&node.id()) {
            continue; // a prefix node (dry run: still there)
        }
        let what = format!("dead node {}: in no '{prefix}/' service", node.who());
        if !args.all {
            println!("left     {what} (bench clean --all removes it)");
            others += 1;
            continue;
        }
        removal.remove(node, &what);
    }

    Ok(others)
}

pub fn run(args: &CleanArgs) -> Result<(), Failure> {
    ServiceNames::new(&args.prefix)?;
    let prefix = &args.prefix;
    let mut removal = Removal {
        dry_run: args.dry_run,
        removed: 0,
        failures: Vec::new(),
    };
    let verb = removal.verb();
    let before = census::services_under(prefix)?;
    let dead = dead_nodes_of(&before);
    let seen: Vec<u128> = dead.keys().copied().collect();
    for (node, services) in dead.into_values() {
        let what = format!("dead node {}: was in {}", node.who(), services.join(", "));
        removal.remove(node, &what);
    }
    let after = what_is_left(args, &before)?;
    let removed_services = report_removed_services(&before, &after, verb);
    let live_services = report_left(&after);
    let others = dead_elsewhere(args, &seen, &mut removal)?;
    println!(
        "bench clean: prefix '{prefix}'{}: {} {} dead node(s) and {removed_services} service(s); {live_services} service(s) in use by live processes{}",
        if args.all { " and --all" } else { "" },
        verb.trim_end(),
        removal.removed,
        if others > 0 {
            format!("; {others} dead node(s) outside the prefix left")
        } else {
            String::new()
        }
    );
    if removal.failures.is_empty() {
        Ok(())
    } else {
        Err(Failure::Step {
            step: "clean",
            why: format!(
                "{} dead node(s) could not be removed: {}",
                removal.failures.len(),
                removal.failures.join(", ")
            ),
        })
    }
}
