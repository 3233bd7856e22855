"""A site: the identities, certificates and access rules of one formation on a real mesh.

`plan` decides who is in it and where each listens, `write` makes the keys and the zenoh configs,
`load` reads a site back for the launchers (docs/site.md).
"""

from swarm.site.layout import Site, SiteNode, load, plan, write

__all__ = ["Site", "SiteNode", "load", "plan", "write"]
