"""wcm_coupling"""
