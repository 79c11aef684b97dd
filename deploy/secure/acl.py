"""Who may publish what on the mesh: the identity table and the router's access-control rules.

Each service authenticates with its own certificate (common name = service name). The router
denies by default and allows, per common name, exactly the keys that service publishes in
schemas/topics.py (tests/unit/test_secure_profile.py checks the table against the registry's doc
strings). Reading is open to every authenticated identity: the mesh carries nothing secret from
a service of the same deployment, and the recorder must see everything.

Zenoh's `**` does not match a chunk starting with `@` (a verbatim chunk), so the liveliness space
`harpia/@live/**` and the late-joiner machinery of zenoh.ext advanced publishers and subscribers
(`<key>/@adv/pub/...`: the publisher's cache queryable and token; `<key>/@adv/sub/...`: a
subscriber's token) need rules of their own.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from harpia.schemas.topics import (
    FAULT_DECISION,
    FAULT_QUERY,
    GOALS_ACCEPTED,
    GOALS_REQUEST,
    LOG,
    MISSION_DISPATCH,
    MISSION_STATUS,
    PATHS_REPLY,
    PATHS_REQUEST,
    PLANNING_PLAN,
    PLANNING_PROBLEM,
    VEHICLE_COMMAND,
    VEHICLE_REPLY,
    VEHICLE_TELEMETRY,
)

LIVE = "harpia/@live"
ADV = "harpia/**/@adv/**"  # every advanced publisher's and subscriber's own keys

# Every message kind Zenoh's ACL knows (zenoh-config 1.10 AclMessage).
ALL_MESSAGES = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
)


@dataclass(frozen=True)
class Identity:
    name: str  # certificate common name
    publishes: tuple[str, ...]  # topic names (schemas/topics.py) it may put on
    token: bool  # declares the liveliness token harpia/@live/<uav>/<name>
    why: str


IDENTITIES: tuple[Identity, ...] = (
    Identity(
        "vehicle",
        (VEHICLE_TELEMETRY, VEHICLE_REPLY, LOG),
        True,
        "only the vehicle reports telemetry and answers commands: nobody can fake its position or an ack",
    ),
    Identity(
        "mission",
        (
            VEHICLE_COMMAND,
            PLANNING_PROBLEM,
            FAULT_QUERY,
            PATHS_REQUEST,
            MISSION_DISPATCH,
            MISSION_STATUS,
            LOG,
        ),
        True,
        "only the mission manager commands the drone and dispatches actions",
    ),
    Identity(
        "goals",
        (GOALS_ACCEPTED, PLANNING_PROBLEM, PATHS_REQUEST, LOG),
        True,
        "the goal manager validates operator requests and asks for the first plan and route table",
    ),
    Identity("planning", (PLANNING_PLAN, LOG), True, "only the task planner answers with plans"),
    Identity("paths", (PATHS_REPLY, LOG), True, "only the path planner answers with routes"),
    Identity("fault", (FAULT_DECISION, LOG), True, "only the fault detector decides on faults"),
    Identity("recorder", (LOG,), True, "the recorder reads everything and writes nothing but its log"),
    Identity(
        "operator",
        (GOALS_REQUEST,),
        False,
        "an operator (harpia run / harpia goals) may only ask the goal manager, never the drone",
    ),
    Identity(
        "launcher",
        (LOG,),
        False,
        "the launcher watches liveliness and logs restarts; it sends no mission traffic",
    ),
)

BY_NAME: dict[str, Identity] = {i.name: i for i in IDENTITIES}


def _rule(rid: str, messages: tuple[str, ...], flows: list[str], keys: list[str]) -> dict[str, Any]:
    return {"id": rid, "permission": "allow", "flows": flows, "messages": list(messages), "key_exprs": keys}


Commented = tuple[str, dict[str, Any]]


def recorder_keys(uavs: list[str]) -> list[str]:
    """The recorder's queryables: message counts (harpia run waits on them) and the history a
    restarted service rebuilds its state from (services/mesh/recovery.py)."""
    return [f"harpia/{u}/@recorder/**" for u in uavs]


def access_control(uavs: list[str], peer_routers: bool = False) -> dict[str, list[Commented]]:
    """The router's rules, subjects and policies, each object with the comment that says why."""
    rec = recorder_keys(uavs)
    rules: list[Commented] = [
        (
            "The recorder answers queries for its counts and its history (crash recovery): only it.",
            _rule("recorder-history", ("declare_queryable", "reply"), ["ingress"], rec),
        ),
        (
            "Any authenticated identity may subscribe, query and watch liveliness: reading is open.",
            _rule(
                "read",
                ("declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query"),
                ["ingress"],
                ["harpia/**", f"{LIVE}/**", ADV, *rec],
            ),
        ),
        (
            "An advanced (late-joiner) subscriber announces itself with a token under <key>/@adv/sub/: "
            "it receives, it does not publish.",
            _rule("read-history", ("liveliness_token",), ["ingress"], ["harpia/**/@adv/sub/**"]),
        ),
        (
            "The router delivers samples, declarations, replies and tokens to every authenticated client.",
            _rule("deliver", ALL_MESSAGES, ["egress"], ["harpia/**", f"{LIVE}/**", ADV, *rec]),
        ),
    ]
    subjects: list[Commented] = []
    policies: list[Commented] = []
    for ident in IDENTITIES:
        keys = [f"harpia/{u}/{t}" for u in uavs for t in ident.publishes]
        rules.append(
            (
                f"{ident.name}: {ident.why}. It may put (and answer queries) on its own keys only.",
                _rule(f"publish-{ident.name}", ("put", "declare_queryable", "reply"), ["ingress"], keys),
            )
        )
        rules.append(
            (
                f"{ident.name}: a late-joiner cache (advanced publisher) on its own keys only: the cache's "
                "queryable, its answers and its token under <key>/@adv/pub/.",
                _rule(
                    f"cache-{ident.name}",
                    ("declare_queryable", "reply", "liveliness_token"),
                    ["ingress"],
                    [f"{k}/@adv/pub/**" for k in keys],
                ),
            )
        )
        mine = ["read", "read-history", "deliver", f"publish-{ident.name}", f"cache-{ident.name}"]
        if ident.name == "recorder":
            mine.append("recorder-history")
        if ident.token:
            mine.append(f"live-{ident.name}")
            rules.append(
                (
                    f"{ident.name}: shows itself alive under its own name only (no impersonated liveliness).",
                    _rule(
                        f"live-{ident.name}",
                        ("liveliness_token",),
                        ["ingress"],
                        [f"{LIVE}/{u}/{ident.name}" for u in uavs],
                    ),
                )
            )
        subjects.append(
            (
                f"a client certificate with common name {ident.name!r}",
                {"id": ident.name, "cert_common_names": [ident.name]},
            )
        )
        policies.append(
            (
                f"{ident.name}: read, plus its own keys",
                {"id": f"policy-{ident.name}", "subjects": [ident.name], "rules": mine},
            )
        )
    if peer_routers:
        rules.append(
            (
                "Another site's router forwards what its own rules let in: the routers of one deployment "
                "trust each other, and each enforces the per-service rules on its own clients.",
                _rule("peer-router", ALL_MESSAGES, ["ingress", "egress"], ["harpia/**", f"{LIVE}/**"]),
            )
        )
        subjects.append(("another site's router", {"id": "router", "cert_common_names": ["router"]}))
        policies.append(
            ("router: forwards everything", {"id": "policy-router", "subjects": ["router"], "rules": ["peer-router"]})
        )
    return {"rules": rules, "subjects": subjects, "policies": policies}


def plain(sections: dict[str, list[Commented]]) -> dict[str, Any]:
    """The `access_control` object without comments; default deny: what no rule allows is dropped."""
    out: dict[str, Any] = {"enabled": True, "default_permission": "deny"}
    out.update({k: [obj for _, obj in v] for k, v in sections.items()})
    return out
