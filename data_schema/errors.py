"""Errors of the campaign layer (kept free of the application package)."""


class CampaignFileError(ValueError):
    """A file that cannot be read as a campaign (missing, not netCDF, no groups)."""


class SchemaError(ValueError):
    """A dataset that does not follow the campaign layout; carries the problems."""

    def __init__(self, problems):
        self.problems = list(problems)
        head = "; ".join(str(p) for p in self.problems[:3])
        more = f" (and {len(self.problems) - 3} more)" if len(self.problems) > 3 else ""
        super().__init__(f"campaign does not follow the layout: {head}{more}")
