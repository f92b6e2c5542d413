"""The router's default-deny access-control list, built from the key module so that it cannot
drift from the keys the nodes use."""

from __future__ import annotations

from etc_cosim.protocol import CONTROLLER, MONITOR, OBSERVER, PEERS, PLANT, ROUTER
from etc_cosim.wire.keys import Keys


def access_control(run_id: str, n_joints: int) -> dict:
    """The router's default-deny ACL for a run: exactly the flows of docs/design.md, by
    certificate common name (the role).

    At the router, `ingress` is what a session sends in and `egress` what the router passes on;
    a put needs both, and so does the declaration of the subscriber it is routed to (or the
    publisher filters the put at its source).
    """
    k = Keys(run_id, n_joints)
    flows = [  # (publisher, key expressions, subscribers)
        (PLANT, [k.measurement], [OBSERVER, MONITOR]),
        (PLANT, [f"{k.root}/link/sample/*"], [CONTROLLER, MONITOR]),
        (PLANT, [k.truth, k.report, k.sync("end")], [OBSERVER, CONTROLLER, MONITOR]),
        (OBSERVER, [k.estimate], [PLANT, MONITOR]),
        (CONTROLLER, [f"{k.root}/link/command/*", f"{k.root}/sync/nocommand/*"],
         [PLANT, MONITOR]),
    ]
    rules: list[dict] = []
    policies: list[dict] = []

    def allow(subject: str, messages: list[str], flow: str, key_exprs: list[str]) -> None:
        rid = f"r{len(rules)}"
        rules.append({"id": rid, "messages": messages, "flows": [flow], "permission": "allow",
                      "key_exprs": key_exprs})
        policies.append({"rules": [rid], "subjects": [subject]})

    for pub, kes, subs in flows:
        allow(pub, ["put"], "ingress", kes)
        allow(pub, ["declare_subscriber"], "egress", kes)
        for s in subs:
            allow(s, ["put"], "egress", kes)
            allow(s, ["declare_subscriber"], "ingress", kes)
    # the monitor may subscribe to anything of a run and publish nothing; its subscription is
    # declared to every publisher, or a key that only the monitor hears (the truth) is filtered
    # at its source and never sent
    allow(MONITOR, ["declare_subscriber"], "ingress", [f"{k.root}/**"])
    allow(MONITOR, ["put"], "egress", [f"{k.root}/**"])
    for pub in (PLANT, OBSERVER, CONTROLLER):
        allow(pub, ["declare_subscriber"], "egress", [f"{k.root}/**"])
    roles = [PLANT, OBSERVER, CONTROLLER, MONITOR]
    for r in roles:   # liveliness: each its own token, everyone sees all of the run's
        allow(r, ["liveliness_token"], "ingress", [k.alive(r)])
        allow(r, ["liveliness_token", "declare_liveliness_subscriber", "liveliness_query"],
              "egress", [k.alive("*")])
        allow(r, ["declare_liveliness_subscriber", "liveliness_query"], "ingress", [k.alive("*")])
        allow(r, ["liveliness_token"], "egress", [k.alive("*")])
    for r in PEERS:   # the plant gathers their counters
        allow(r, ["declare_queryable", "reply"], "ingress", [k.stats(r)])
        allow(r, ["query"], "egress", [k.stats(r)])
        allow(PLANT, ["query"], "ingress", [k.stats(r)])
        allow(PLANT, ["declare_queryable", "reply"], "egress", [k.stats(r)])
    # routers linked to each other pass every run's traffic on: each trusts the others
    every = ["put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
             "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"]
    for flow in ("ingress", "egress"):
        allow(ROUTER, every, flow, [f"{k.root}/**"])
    roles.append(ROUTER)
    subjects = [{"id": r, "cert_common_names": [r]} for r in roles]
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}
