"""Nonlinear NASA GTM T2 (GTM_DesignSim), from ../shared/gtm/AERO_MODEL.md; data in plant_service/gtm_data."""
