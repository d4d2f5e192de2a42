"""wcm_flow"""
