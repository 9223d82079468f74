"""`swarmctl keys`: a swarm's CA and identity certificates (docs/security.md).

    swarmctl keys init DIR --swarm NAME --vehicles 1-3 --operators alice[,bob] [--observers eve]
                           [--routers gcs]
    swarmctl keys add DIR vehicle 4 | operator carol | observer dan   (re-issue: same command)
    swarmctl keys revoke DIR operator-bob
    swarmctl keys rotate DIR                                          (new CA generation)
    swarmctl keys list DIR
"""
from __future__ import annotations

from .errors import UsageError


def register(sub) -> None:
    keys = sub.add_parser("keys", help="swarm CA and identity certificates (mutual TLS, signed "
                                       "commands)")
    ks = keys.add_subparsers(dest="keys_command", required=True)
    init = ks.add_parser("init", help="a new CA and one certificate + key per identity")
    init.add_argument("dir", help="key directory (created, mode 0700)")
    init.add_argument("--swarm", required=True, help="swarm name (the config's swarm.name)")
    init.add_argument("--vehicles", required=True, metavar="IDS", help="vehicle ids, e.g. 1-3,5")
    init.add_argument("--operators", required=True, metavar="NAMES", help="e.g. alice,bob")
    init.add_argument("--observers", default="", metavar="NAMES", help="read-only identities")
    init.add_argument("--routers", default="", metavar="NAMES",
                      help="Zenoh routers between hosts (python -m swarmctl.bus.session --keys)")
    init.add_argument("--host", action="append", default=[], metavar="NAME|IP",
                      help="extra DNS name or IP in every certificate (repeatable)")
    init.add_argument("--force", action="store_true", help="overwrite an existing key directory")
    init.set_defaults(func=cmd_init)
    add = ks.add_parser("add", help="issue one more identity (or re-issue one, revoking the old)")
    add.add_argument("dir")
    add.add_argument("role", choices=["vehicle", "operator", "observer", "router"])
    add.add_argument("name", help="vehicle id or person/service name")
    add.add_argument("--host", action="append", default=[], metavar="NAME|IP")
    add.set_defaults(func=cmd_add)
    rev = ks.add_parser("revoke", help="drop an identity from the roster (swarm.json)")
    rev.add_argument("dir")
    rev.add_argument("identity", help="e.g. operator-bob, vehicle-3")
    rev.set_defaults(func=cmd_revoke)
    rot = ks.add_parser("rotate", help="new CA generation: every identity re-issued, every "
                                       "certificate of the old CA refused")
    rot.add_argument("dir")
    rot.add_argument("--host", action="append", default=[], metavar="NAME|IP")
    rot.set_defaults(func=cmd_rotate)
    ls = ks.add_parser("list", help="the roster: identities, common names, revoked")
    ls.add_argument("dir")
    ls.set_defaults(func=cmd_list)


def _names(text: str, what: str) -> list[str]:
    return [n.strip() for n in str(text).split(",") if n.strip()]


def _keys():
    from ..security import keys as K
    return K


def _run(fn):
    K = _keys()
    try:
        return fn(K)
    except K.KeyError_ as exc:
        raise UsageError(str(exc)) from None


def _files_line(d, roster) -> str:
    return (f"{d}: CA generation {roster.generation} of swarm {roster.swarm}; "
            f"{len(roster.identities)} identities: {', '.join(sorted(roster.identities))}")


def cmd_init(args) -> int:
    def go(K):
        r = K.init_dir(args.dir, args.swarm, K.parse_range(args.vehicles),
                       _names(args.operators, "--operators"), _names(args.observers, "--observers"),
                       tuple(args.host), force=args.force, routers=_names(args.routers, "--routers"))
        print(_files_line(args.dir, r))
        print(f"copy to each host: ca.pem, {K.ROSTER} and that host's <identity>.pem/.key; "
              f"keep ca.key off the vehicles")
    return _run(go) or 0


def cmd_add(args) -> int:
    def go(K):
        who = K.add(args.dir, args.role, args.name, tuple(args.host))
        again = f" (re-issue {who.issue}: the previous certificate is revoked)" if who.issue > 1 else ""
        print(f"{args.dir}: issued {who.ident} ({who.common_name}){again}; copy the new "
              f"{K.ROSTER} to every host")
    return _run(go) or 0


def cmd_revoke(args) -> int:
    def go(K):
        rec = K.revoke(args.dir, args.identity)
        print(f"{args.dir}: revoked {rec['ident']} ({rec['cn']}, serial {rec['serial']}); copy "
              f"the new {K.ROSTER} to every host and restart its swarmctl processes")
    return _run(go) or 0


def cmd_rotate(args) -> int:
    def go(K):
        r = K.rotate(args.dir, tuple(args.host))
        print(_files_line(args.dir, r))
        print("every host needs the new ca.pem, swarm.json and its new key pair; certificates "
              "of the old CA no longer connect")
    return _run(go) or 0


def cmd_list(args) -> int:
    def go(K):
        from pathlib import Path
        r = K.load_roster(Path(args.dir) / K.ROSTER)
        print(_files_line(args.dir, r))
        for ident, v in sorted(r.identities.items()):
            print(f"  {ident:24s} {v['role']:9s} {v['cn']}  serial {v['serial']}")
        for v in r.revoked:
            print(f"  revoked {v['ident']:16s} {v['cn']}  serial {v['serial']}")
    return _run(go) or 0
