"""``kincal plugins``: the loaded plugins, what each provides and where it came from."""

from __future__ import annotations

import argparse

from kincal.plugin.manager import build_plugin_manager, describe_plugins, load_registry


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("plugins", help="list plugins, their instruments and error-function bases",
        description="List every loaded plugin (built-in, installed entry points, --plugins-dir files), where it was loaded from and the instruments, error-function bases and machine folders it provides.")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    manager = build_plugin_manager(autoload=False if args.no_entry_points else None, plugin_paths=tuple(args.plugins_dir))
    print(describe_plugins(manager, load_registry(manager)))
    return 0
