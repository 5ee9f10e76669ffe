"""Shared helpers of the nav tests (explicit harvest table: no dependency on the harvest FE model)."""

from piezonav.nav.params import PAPER_P3_POWER_W, PAPER_P3_RPM, make_params

TABLE = {"harvest_rpm": PAPER_P3_RPM, "harvest_power_w": PAPER_P3_POWER_W}


def mk(**kw):
    return make_params(**{**TABLE, **kw})
