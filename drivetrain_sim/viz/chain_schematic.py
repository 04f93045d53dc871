"""
The machine picture of a described drivetrain: a schematic.Machine laid out from its Assembly.

Every inertia of the Assembly is a disc (engine to road, left to right); an
element joining inertias (its connects(): a coupling's two, an absorber's
host and its own disc) is a torsion bar when it is a spring of the Assembly
(its spring_names: the bar's painted lines twist with its ends' marks) and
a grey rigid link otherwise (an ideal gear). A branch (a differential's two
half-shafts) opens a lane below; an absorber hangs below its host. The
disc's radius grows with the logarithm of its inertia (RADII: the lightest
to the heaviest), so a 0.004 kg·m² pinion and a 139 kg·m² vehicle both read. Driven by the
Assembly's names and the elements' connects() alone: a new element kind
that joins inertias is drawn with no change here.
"""

import numpy as np

from .schematic import Machine

#: Distance between neighbouring discs, along the chain and between lanes.
DX, DY = 2.8, 2.6
#: Smallest and largest disc radius.
RADII = (0.35, 1.0)
_COLORS = ((240, 150, 40), (90, 160, 230), (120, 200, 110), (220, 90, 160),
           (240, 200, 80), (150, 120, 230), (80, 200, 200), (200, 200, 200),
           (250, 140, 140), (140, 250, 180))


def _edges(assembly):
    """
    Return [(element name, inertia a, inertia b)] of every element joining two inertias.

    And the set of the inertias an element adds and hangs on one host (an
    absorber's disc): drawn below the host, not after it.
    """
    edges, hanging = [], set()
    for element in assembly.description.elements:
        own = [name for name, _ in element.inertias()]
        ends = list(element.connects()) + own
        ends = [n for n in dict.fromkeys(ends) if n in assembly.names]
        edges += [(element.name, a, b) for a, b in zip(ends, ends[1:])]
        if len(element.connects()) == 1:
            hanging.update(own)
    return edges, hanging


def _inertias(assembly):
    """Return {inertia name: kg·m²} of every disc."""
    found = {}
    for element in assembly.description.elements:
        found.update(dict(element.inertias()))
    return {name: float(found.get(name, 1.0)) for name in assembly.names}


def _places(assembly, edges, hanging):
    """Return {inertia: (column, lane)}: breadth-first from the engine, a new lane a branch."""
    neighbours = {name: [] for name in assembly.names}
    for _, a, b in edges:
        neighbours[a].append(b)
        neighbours[b].append(a)
    places, lanes = {}, 0
    for root in [assembly.names[assembly.engine]] + list(assembly.names):
        if root in places:
            continue
        places[root] = (0, lanes)
        lanes += 1
        queue = [root]
        while queue:
            here = queue.pop(0)
            column, lane = places[here]
            first = True
            for there in neighbours[here]:
                if there in places:
                    continue
                if there in hanging:
                    places[there] = (column, lanes)
                    lanes += 1
                elif first:
                    places[there] = (column + 1, lane)
                    first = False
                else:
                    places[there] = (column + 1, lanes)
                    lanes += 1
                queue.append(there)
    return places


def machine(assembly) -> Machine:
    """Return the Machine of an Assembly (discs in the order of assembly.names)."""
    edges, hanging = _edges(assembly)
    places = _places(assembly, edges, hanging)
    inertia = _inertias(assembly)
    logs = np.log10(np.array([inertia[n] for n in assembly.names]))
    span = float(logs.max() - logs.min()) or 1.0
    radius = {n: RADII[0] + (RADII[1] - RADII[0]) * float((lg - logs.min()) / span)
              for n, lg in zip(assembly.names, logs)}
    centre = {n: (DX * c, DY * lane) for n, (c, lane) in places.items()}
    discs = tuple((n, centre[n], radius[n], _COLORS[k % len(_COLORS)])
                  for k, n in enumerate(assembly.names))
    index = {n: k for k, n in enumerate(assembly.names)}
    bars, colors, links, labels = [], [], [], []
    for name, a, b in edges:
        p0, p1 = np.array(centre[a], float), np.array(centre[b], float)
        axis = (p1 - p0) / (np.linalg.norm(p1 - p0) or 1.0)
        start, end = p0 + radius[a] * axis, p1 - radius[b] * axis
        if name in assembly.spring_names:
            bars.append((name, tuple(start), tuple(end), 0.2, index[a], index[b]))
            colors.append(discs[index[a]][3])
            labels.append(tuple((start + end) / 2 + np.array([0.0, 0.45])))
        else:
            links.append((tuple(start), tuple(end)))
    disc_labels = [(c[0], c[1] - r - 0.35) for _, c, r, _ in discs]
    xs = [c[0] for _, c, _, _ in discs]
    ys = [c[1] for _, c, _, _ in discs]
    bounds = ((min(xs) - 1.6, max(xs) + 1.6), (min(ys) - 2.2, max(ys) + 1.6))
    return Machine(discs=discs, bars=tuple(bars), bar_colors=tuple(colors),
                   label_positions=tuple(disc_labels + labels), readout_positions=(),
                   scale_position=(min(xs), min(ys) - 1.9), bounds=bounds,
                   links=tuple(links))
