"""Contact distributions from hydroelastic contact, and the tactile pin's force."""

from systems.contact._distribution import (
    ContactDistributions,
    add_contact_distributions,
)
from systems.contact._hydroelastic_faces import (
    polygon_moments,
    polygon_starts,
    read_surface_faces,
)
from systems.contact._message import (
    body_name_table,
    message_surface_rows,
)
from systems.contact._moments import (
    ROW_SIZE,
    pool_surface_rows,
    weighted_row,
)
from systems.contact._pairs import (
    ContactPair,
    points_in_frame,
    resolve_body,
)
from systems.contact._pin_force import (
    PinContactForce,
)

__all__ = [
    "ContactDistributions",
    "ContactPair",
    "PinContactForce",
    "ROW_SIZE",
    "add_contact_distributions",
    "body_name_table",
    "message_surface_rows",
    "points_in_frame",
    "polygon_moments",
    "polygon_starts",
    "pool_surface_rows",
    "read_surface_faces",
    "resolve_body",
    "weighted_row",
]
