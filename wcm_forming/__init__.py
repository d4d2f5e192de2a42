"""wcm_forming"""
