"""Radio model: who can hear whom in a round, directly or relayed over the connectivity graph.

Fully connected by default (the paper's assumption: the network is connected at least once per
round). With a range of R cells, two agents are linked when their Euclidean distance is at most R,
and a message reaches every agent of the sender's connected component by multi-hop relay; agents
in different components cannot exchange anything that round (the graph may be disconnected).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .world import Cell


@dataclass(frozen=True)
class RadioModel:
    range_cells: float | None = None  # None: fully connected

    def components(self, positions: list[Cell]) -> list[int]:
        """component[i] for agent i; agents with equal numbers can communicate this round."""
        if self.range_cells is None:
            return [0] * len(positions)
        import networkx as nx  # only for a limited range: the default (fully connected) runs without it

        graph = nx.Graph()
        graph.add_nodes_from(range(len(positions)))
        for a in range(len(positions)):
            for b in range(a + 1, len(positions)):
                (ra, ca), (rb, cb) = positions[a], positions[b]
                if math.hypot(ra - rb, ca - cb) <= self.range_cells:
                    graph.add_edge(a, b)
        component = [0] * len(positions)
        # Number components by their smallest member, so the labelling never depends on set order.
        for members in nx.connected_components(graph):
            label = min(members)
            for member in members:
                component[member] = label
        return component

    def describe(self) -> str:
        return "fully connected" if self.range_cells is None else f"range {self.range_cells:g} cells, multi-hop relay"
