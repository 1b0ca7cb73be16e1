"""Each engine's own stability boundary: the flutter and divergence loads its integrator puts
on the column, measured from the engine (``step_map``: the linear map of K steps by central
differences; ``loads``: where its growth rate crosses zero), predicted from the integrator's
linear step map (``predictions``), over a ladder of steps (``ladder``), stored as a study
(``study``) and drawn (``plots``)."""
